"""The scene layer: the validated specs (scene, sweep, precision), their rules and their error messages."""
