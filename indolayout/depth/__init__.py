"""Monocular depth from RGB (the thesis' chapter 4): view-synthesis geometry
(:mod:`~indolayout.depth.camera`), the self-supervised and supervised losses
(:mod:`~indolayout.depth.losses`), frame pairs from the dataset's trajectories
(:mod:`~indolayout.depth.pairs`), the Table 4.1 metrics (:mod:`~indolayout.depth.metrics`)
and training (:mod:`~indolayout.depth.train`). The network itself is the ``depth_rgb`` model
of :mod:`indolayout.models` (:class:`indolayout.models.depth_net.DepthRGB`)."""
