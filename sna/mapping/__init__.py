"""Mapping: the occupancy grid over the mission area and its distance transforms (section IV.B).

* :mod:`sna.mapping.occupancy`: grid geometry (ENU metres ↔ cells), log-odds updates from laser
  samples, loading a known obstacle matrix.
* :mod:`sna.mapping.distance`: the Fig. 8 mask transforms (chessboard, city block, chamfer), the
  exact Euclidean transform, the normalized map of Fig. 9.
* :mod:`sna.mapping.incremental`: the exact incremental Euclidean transform (the outlook).
* :mod:`sna.mapping.figures`: the Fig. 9 picture.
"""

__all__: list[str] = []
