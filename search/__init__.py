"""Reconstruction: find the pre-impact velocities that reproduce the evidence.

:func:`~search.forward.reconstruct` runs the forward Nelder-Mead search (the main method) or the
paper's staged method; both return a :class:`~search.result.Reconstruction`.
"""
