"""Optimal control with the MTG-driven model (paper §6.2, Eqs. 15-16): the tracking cost and its
weights (:mod:`.weights`), the bounds (:mod:`.bounds`), the CasADi transcription pieces
(:mod:`.transcription`) and the tracking dynamic optimisation of a measured trial (:mod:`.track`).
CasADi is imported only inside the functions that need it."""
