"""The comparison's statistics, re-exported from :mod:`ddhls_gym.studies.statistics` (where they live)."""

from ddhls_gym.studies.statistics import aggregate, iqm, normalized_score, stratified_bootstrap_ci

__all__ = ["aggregate", "iqm", "normalized_score", "stratified_bootstrap_ci"]
