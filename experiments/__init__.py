"""experiments: see docs/design.md. Layering: experiments -> agents -> indolayout ->
pointnav_env."""
