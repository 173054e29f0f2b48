"""Agents: controllers as policies, residual composition, SB3 training, paired evaluation and reports.

This is the only package that imports torch or Stable-Baselines3 (and only in the modules that train).
"""
