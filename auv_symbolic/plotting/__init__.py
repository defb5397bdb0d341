"""Matplotlib figures. Every function takes an optional ``ax`` (or ``fig``) and
returns the figure; nothing touches pyplot's global state except creating a
figure when none is given (``matplotlib.figure.Figure``, not ``pyplot``).
"""
