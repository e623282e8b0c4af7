"""The validation set is disjoint from every benchmark suite case."""

from ddhls_gym.agents.validation import VALIDATION_CASES
from ddhls_gym.task.suites import list_cases


def test_no_validation_episode_is_a_suite_case():
    suite = [(c.reference, c.plant or None) for version in (1, 2) for c in list_cases(version=version)]
    for name, reference, plant, _ in VALIDATION_CASES:
        for ref, p in suite:
            assert not (ref == reference and (p or None) == plant), name
        assert reference not in [ref for ref, _ in suite], name
