"""Bad-input cases of ``tests/test_bad_inputs.py`` that fail in families owned by other
branches (their source is not edited on the battery branch).

Each is marked ``xfail(strict=True, reason="fixed on branch <name>")``: after the owning
branch is merged the case XPASSes (a strict failure), and its line here is removed.
Generated from a run of the battery; ids are ``"<callable>(<argument>:<variant>)"``.
"""

XFAIL_BY_BRANCH: dict[str, tuple[str, ...]] = {}
