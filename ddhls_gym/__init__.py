"""ddhls-gym: an RL benchmark for nanometre-scale, friction-dominated motion control.

Importing the package registers the Gymnasium IDs (``ddhls_gym/DDHLS-v2``,
``ddhls_gym/DDHLSResidual-v2``, and the deprecated ``-v1`` of both) with lazy string entry points;
the environment modules themselves load only when an env is made. The physics core
(``ddhls_gym.physics``) contains no gymnasium, torch or stable-baselines3 code.

The subpackages follow the layers (``docs/dependencies.md``): ``physics`` (the plant), ``task``
(references, suites, metrics, observation layout, the controller registry), ``envs`` (the environments;
``envs.residual`` the residual one), ``baselines`` (PID, AACA, ACRFIM), ``studies`` (procedures that run
environments: evaluation, tuning, bench, verification, regime map), ``agents`` (torch and
stable-baselines3) and ``cli``. Module paths of earlier releases (``ddhls_gym.evaluate``,
``ddhls_gym.references``, ``ddhls_gym.envs.residual_env``, …) still import (:mod:`ddhls_gym._moved`).
"""

__version__ = "0.14.0"


def _register() -> None:
    try:
        from gymnasium.envs.registration import register, registry
    except ImportError:  # pragma: no cover - gymnasium is a dependency; physics works without it
        return
    envs = {  # id: (module, class, vector module, vector class)
        "ddhls_gym/DDHLS-v2": ("ddhls_env", "DDHLSEnv", "vector", "DDHLSVectorEnv"),
        "ddhls_gym/DDHLSResidual-v2": ("residual.env", "DDHLSResidualEnv", "residual.vector",
                                       "DDHLSResidualVectorEnv"),
        "ddhls_gym/DDHLS-v1": ("ddhls_env", "DDHLSEnvV1", "vector", "DDHLSVectorEnvV1"),
        "ddhls_gym/DDHLSResidual-v1": ("residual.env", "DDHLSResidualEnvV1", "residual.vector",
                                       "DDHLSResidualVectorEnvV1"),
    }
    for env_id, (module, cls, vector_module, vector_cls) in envs.items():
        if env_id not in registry:
            register(id=env_id, entry_point=f"ddhls_gym.envs.{module}:{cls}",
                     vector_entry_point=f"ddhls_gym.envs.{vector_module}:{vector_cls}", nondeterministic=False)


_register()

from ddhls_gym import _moved  # noqa: E402  (earlier module paths; imports nothing else)

_moved.install()
