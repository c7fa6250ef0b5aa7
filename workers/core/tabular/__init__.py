"""Discrete tasks (seed Chapter 4): compiled Q-learning, its budgets and Q-value transfer."""
