"""Policies: scripted baselines, actor/critic networks, TD3, GA-TD3, GM-TD3, checkpoints."""
