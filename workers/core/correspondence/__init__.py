"""Maps between a target's and a source's variables that respect the dynamics.

ReBA (:mod:`workers.core.reba`) matches rewards and keeps local geometry; nothing in it asks
that a mapped transition be one the source could make, and a map can score well in Eq. 5.12
while feeding the source policy meaningless states. This package adds what ReBA lacks:

* :mod:`~workers.core.correspondence.dynamics_error`: how far a map's transitions are from the
  source's transition model ``Φ̂_X`` (dynamics cycle-consistency, Zhang et al., ICLR 2021),
  relative to a map that predicts no change, for any pair of maps;
* :mod:`~workers.core.correspondence.matching`: a variable-by-variable initialiser from linear
  fits of both datasets' dynamics (quantities that survive reordering, rescaling and sign
  flips, matched by assignment and refined by swaps: a small graph matching);
* :mod:`~workers.core.correspondence.kinematics`: position–velocity pairs, which a change of
  variables keeps and a matching keeps together;
* :mod:`~workers.core.correspondence.search`: an iterated local search over matchings, each
  scored by the source's transition model;
* :mod:`~workers.core.correspondence.affine`: affine maps of normalised points, both ways;
* :mod:`~workers.core.correspondence.fit`: the searched matchings and other starts, ranked by
  their dynamics error on held-out target transitions.
"""
