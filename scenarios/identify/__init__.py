"""Identification of the plant from an experiment (``sliding-star identify``, docs/identification.md).

``excitation`` designs the exciting trajectory, ``experiment`` runs it in closed loop, ``model``
holds the unknowns and the regressor, ``calibration`` the arm lengths, ``estimate`` the least
squares, ``core`` the stages in order, ``report`` and ``command`` the files and the command.
"""
