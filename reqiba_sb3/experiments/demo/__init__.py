"""``reqiba demo``: the shipped models against every baseline, then trained again, evaluated and plotted;
:mod:`~reqiba_sb3.experiments.demo.models` regenerates the shipped models."""
