"""agents: see ARCHITECTURE in the README. Layering: experiments -> agents -> indolayout -> pointnav_env."""
