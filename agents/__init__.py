"""Learned residual controllers on top of AACA (stable-baselines3, torch).

Nothing is implemented here yet: training, configs and shipped policies arrive with the residual-agents
issue. This is the only package allowed to import torch and stable-baselines3.
"""
