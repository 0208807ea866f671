"""fusionkit: a plugin-based INS/GPS sensor-fusion framework for land vehicles.

It implements, and goes beyond, the integrated navigation system of Stancic and
Graovac, "Land Vehicle Navigation System Based on the Integration of Strap-Down
INS and GPS" (equation numbers in the code refer to that paper).

Conventions (declared once, here; every module follows them)
-----------------------------------------------------------
Units
    SI inside: metres, seconds, radians, m/s, m/s^2, rad/s. Datasheet units
    appear only in config field names that carry them (``gyro_bias_deg_per_h``,
    ``acc_bias_mg``) and are converted at the config boundary.
Frames
    ``n``  navigation frame: local-level North-East-Down (NED).
    ``b``  body frame: Forward-Right-Down (FRD), fixed to the vehicle.
    ``e``  Earth-centred Earth-fixed (ECEF), WGS-84.
    ``i``  inertial frame.
    A suffix names the frame a vector is resolved in (``vel_n``, ``f_b``,
    ``omega_ie_n``); a DCM ``dcm_nb`` maps body to navigation coordinates,
    ``v_n = dcm_nb @ v_b``.
Attitude
    Quaternions are scalar-first ``[w, x, y, z]``, Hamilton product; ``q_nb``
    rotates body vectors into the navigation frame like ``dcm_nb``. Euler
    angles are ``[roll, pitch, yaw]`` of the 3-2-1 (z-y-x) sequence.
Position
    Geodetic latitude and longitude in radians (degrees only in files, with
    ``_deg`` in the column name), ellipsoidal height ``h`` in metres, WGS-84.
Navigation state
    A float64 array of 10: ``[lat, lon, h, vn, ve, vd, qw, qx, qy, qz]``
    (the layout every mechanization and error model shares).
Errors
    ``delta = computed - true`` everywhere; attitude error ``phi`` is defined
    by ``dcm_nb_computed = (I - [phi x]) dcm_nb_true``.
Time
    ``t`` in seconds on the input files' scale; simulated drives start at 0.

Layout (docs/architecture.md)
-----------------------------
``fusionkit.plugin``   the plugin API (the only door between the engine and a plugin)
``fusionkit.nav``      the physics: Earth model, attitude, strapdown, sensors, error model, EKF, damping
``fusionkit.io``       file formats: numeric CSV, fixed-point text output, time scales, run directories
``fusionkit.config``   YAML with line numbers -> validated pydantic config
``fusionkit.sim``      trajectories and the sensor simulator
``fusionkit.engine``   assembly, inputs and the navigator's parts
``fusionkit.eval``     metrics, outage protocols, Allan variance
``fusionkit.study``    ablations, reports, benchmarks
``fusionkit.cli``      the ``fusionkit`` command
"""

from fusionkit._moved import install as _install_moved

__version__ = "0.1.0"

__all__ = ["__version__"]

_install_moved()
