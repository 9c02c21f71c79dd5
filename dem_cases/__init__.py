"""Top of the workbench: scenes, the LIGGGHTS runner, the run store, campaigns and the `dcw` CLI."""
