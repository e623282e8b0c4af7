"""ddhls-gym: an RL benchmark for nanometre-scale, friction-dominated motion control.

Importing the package registers the Gymnasium IDs (``ddhls_gym/DDHLS-v2``,
``ddhls_gym/DDHLSResidual-v2``, the ``-v3`` of both on the plant with a servo loop, and the deprecated
``-v1`` of both) with lazy string entry points;
the environment modules themselves load only when an env is made. The physics core
(``ddhls_gym.physics``) contains no gymnasium, torch or stable-baselines3 code.

The subpackages follow the layers (``docs/dependencies.md``): ``physics`` (the plant), ``task``
(references, suites, metrics, observation layout, the controller registry), ``envs`` (the environments;
``envs.residual`` the residual one), ``baselines`` (PID, AACA, ACRFIM), ``studies`` (procedures that run
environments: evaluation, tuning, bench, verification, regime map), ``agents`` (torch and
stable-baselines3) and ``cli``. Module paths of earlier releases (``ddhls_gym.evaluate``,
``ddhls_gym.references``, ``ddhls_gym.envs.residual_env``, …) still import (:mod:`ddhls_gym._moved`).
"""

__version__ = "0.19.0"

import warnings

#: The environments registered on import: id -> (module, class, vector module, vector class) in ``ddhls_gym.envs``.
_ENVS = {
    "ddhls_gym/DDHLS-v2": ("ddhls_env", "DDHLSEnv", "vector", "DDHLSVectorEnv"),
    "ddhls_gym/DDHLSResidual-v2": ("residual.env", "DDHLSResidualEnv", "residual.vector", "DDHLSResidualVectorEnv"),
    "ddhls_gym/DDHLS-v3": ("ddhls_env", "DDHLSEnvV3", "vector", "DDHLSVectorEnvV3"),
    "ddhls_gym/DDHLSResidual-v3": ("residual.env", "DDHLSResidualEnvV3", "residual.vector",
                                   "DDHLSResidualVectorEnvV3"),
    "ddhls_gym/DDHLS-v1": ("ddhls_env", "DDHLSEnvV1", "vector", "DDHLSVectorEnvV1"),
    "ddhls_gym/DDHLSResidual-v1": ("residual.env", "DDHLSResidualEnvV1", "residual.vector",
                                   "DDHLSResidualVectorEnvV1"),
}
#: Gymnasium's notice on making ``DDHLS-v2`` (or ``DDHLSResidual-v2``) once v3 is registered. ``DDHLS-v2`` stays
#: the default of ``evaluate`` and ``compare`` and is not deprecated, so importing the package filters that notice
#: (the deprecated v1's notice still shows).
V2_NOTICE = r".*ddhls_gym/DDHLS(Residual)?-v2 is out of date"


def _register(envs: dict[str, tuple[str, str, str, str]]) -> None:
    try:
        from gymnasium.envs.registration import register, registry
    except ImportError:  # pragma: no cover - gymnasium is a dependency; physics works without it
        return
    for env_id, (module, cls, vector_module, vector_cls) in envs.items():
        if env_id not in registry:
            register(id=env_id, entry_point=f"ddhls_gym.envs.{module}:{cls}",
                     vector_entry_point=f"ddhls_gym.envs.{vector_module}:{vector_cls}", nondeterministic=False)


_register(_ENVS)
warnings.filterwarnings("ignore", message=V2_NOTICE, category=DeprecationWarning)

from ddhls_gym import _moved  # noqa: E402  (earlier module paths; imports nothing else)

_moved.install()
