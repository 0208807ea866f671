"""fusionkit-baro: a small, real, third-party fusionkit plugin (and the template for writing one).

Components (registered by :mod:`fusionkit_baro.plugin` through the ``fusionkit``
entry-point group):

``aiding/constant_height``
    :class:`~fusionkit_baro.height.ConstantHeight`: for a land vehicle on flat
    ground, the height is known, so ``z = h_INS - h_ref`` with ``R = height_std_m**2``
    bounds the free-inertial vertical channel at every filter epoch.
``damping/constant_gain``
    :class:`~fusionkit_baro.damping.ConstantGain`: the control-signal gains of
    eq. 10, constant in every regime.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
