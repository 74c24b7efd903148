"""Tests of policies/: networks, TD3, MMD, GA operators, checkpoints, training and the experiment."""
