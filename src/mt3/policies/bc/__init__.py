"""Behavioural-cloning baselines from the paper: MT-ACT+ (monolithic) and BC-BC, BC-Ret, Ret-BC.

config (BCConfig), processor (1 cm subsampling, chunk/history labels, augmentation), alignment_data
(synthetic linear alignment trajectories), dataset (BCDataset), normalizer, model (PointNet++ + FiLM +
transformer CVAE), train (`train(method, store, out, config)`), policy (BCPhase, BCPolicy, factories).
Import the submodules directly; this package does not import torch on its own.
"""
