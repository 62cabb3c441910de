"""``run NAME --help`` shows that experiment's own settings with their quick and paper values."""

import pytest

from natural_control.cli import main


def help_text(capfd, *args):
    with pytest.raises(SystemExit):
        main([*args, "--help"])
    return capfd.readouterr().out


def test_run_help_lists_only_the_experiments_settings(capfd):
    text = help_text(capfd, "run", "capacity")
    assert "Figure 4, Table 1" in text
    assert "--radius" in text and "(quick: 1, 2, 3, 4, 5, 7, 10, 11; paper: 1..42)" in " ".join(text.split())
    assert "--representations" in text and "--alpha" not in text and "--dqn-steps" not in text
    text = " ".join(help_text(capfd, "run", "discounted").split())
    assert "--alpha" in text and "discount factors" in text and "--radius" in text and "--solver" not in text


def test_run_help_without_a_known_name_points_to_each_experiments_help(capfd):
    text = " ".join(help_text(capfd, "run").split())
    assert "'run NAME --help' lists its settings" in text and "--alpha" not in text


def test_run_help_describes_deep_baselines_seeds(capfd):
    text = " ".join(help_text(capfd, "run", "deep-baseline").split())
    assert "--seeds VALUE DQN seeds, one training run each" in text
    assert "(quick: 0, 1, 2; paper: 0..4)" in text


def test_every_declared_value_is_accepted_by_its_own_schema_and_every_setting_is_an_option(capfd):
    """The schema is the one declaration: SETTINGS are its values, each accepted by its kind, and
    ``run NAME`` has an option for each, with its help."""
    from natural_control.engine.registry import EXPERIMENTS
    from natural_control.engine.schema import check_schema, scales

    for name in EXPERIMENTS:
        module = EXPERIMENTS[name]
        check_schema(module.schema)
        assert module.settings == scales(module.schema), name
        text = "".join(help_text(capfd, "run", name).split())  # argparse wraps lines, also at hyphens
        for key, setting in module.schema.items():
            assert "".join(f"--{key.replace('_', '-')} VALUE {setting.help}".split()) in text, (name, key)
    text = " ".join(help_text(capfd, "run", "capacity").split())
    assert "--operator VALUE LSQR's design operator" in text and "one of dense, structured, auto" in text


def test_no_setting_name_has_two_meanings():
    """A name shared by experiments has one help text and one kind wherever it appears."""
    from natural_control.engine.compound import ListOf
    from natural_control.engine.registry import EXPERIMENTS

    seen: dict = {}
    for name in EXPERIMENTS:
        for key, setting in EXPERIMENTS[name].schema.items():
            kind = setting.kind
            while isinstance(kind, ListOf):  # one value or a sweep (or groups) of them: the same meaning
                kind = kind.item
            seen.setdefault(key, set()).add((type(kind).__name__, setting.help.split(";")[0][:12]))
    assert "lasso_penalty" in seen and all(len(kinds) == 1 for kinds in seen.values()), seen
