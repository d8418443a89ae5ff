"""Inference: fitting the model's parameters to observed wound curves, and sensitivities.

(Empty for now: `fit` and `sensitivity`, with exact event-time derivatives of a run, go here.)
"""
