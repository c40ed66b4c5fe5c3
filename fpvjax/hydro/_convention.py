"""The one place where capytaine's phase convention is converted.

Capytaine writes harmonic quantities as :math:`\\Re(\\hat q\\, e^{-i\\omega t})`.
fpvjax uses :math:`q(t) = \\Re(\\hat q\\, e^{+i\\omega t})` everywhere (the
convention of WAMIT and WecOptTool), with the incident wave elevation at the
array origin :math:`\\eta(t) = a\\cos(\\omega t)` (a crest at the origin at t = 0),
and at a point :math:`\\eta(x, y, t) = a\\cos(\\omega t - k (x\\cos\\beta + y\\sin\\beta))`.

Going from one convention to the other is complex conjugation of every complex
amplitude (excitation, Froude-Krylov, diffraction, motion RAOs).  Real quantities
(added mass, radiation damping, stiffness) are the same in both.  Compare
WecOptTool's ``change_bem_convention``.
"""

import numpy as np

#: Stored in every hydrodynamic database's attributes.
PHASE_CONVENTION = "q(t) = Re(Q exp(+i omega t)); eta(t) = a cos(omega t) at the array origin"


def from_capytaine(values):
    """Complex amplitudes in capytaine's e^{-i omega t} convention -> fpvjax's e^{+i omega t}."""
    return np.conj(np.asarray(values))
