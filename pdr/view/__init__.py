"""Figures (:mod:`~pdr.view.plots`) and the offline replay page (:mod:`~pdr.view.replay`)."""
