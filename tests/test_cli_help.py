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


def test_run_help_without_a_known_name_lists_every_setting(capfd):
    text = help_text(capfd, "run")
    assert "--alpha" in text and "--dqn-steps" in text


def test_run_help_describes_deep_baselines_seeds(capfd):
    text = " ".join(help_text(capfd, "run", "deep-baseline").split())
    assert "--seeds VALUE DQN seeds, one training run each" in text
    assert "(quick: 0, 1, 2; paper: 0..4)" in text


def test_every_setting_of_every_experiment_is_described_and_accepted(capfd):
    """``run`` builds its options from the descriptions alone (importing no experiment), so a
    setting without one could not be overridden: ``run capacity --operator dense`` was refused."""
    from natural_control.experiments import EXPERIMENTS
    from natural_control.experiments.settings_help import DESCRIPTIONS

    for name in EXPERIMENTS:
        settings = EXPERIMENTS[name].SETTINGS
        assert set(settings["quick"]) | set(settings["paper"]) <= set(DESCRIPTIONS), name
    text = " ".join(help_text(capfd, "run", "capacity").split())
    assert "--operator VALUE LSQR's design operator" in text
