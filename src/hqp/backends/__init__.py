"""Backends of :func:`hqp.solve`: the QP cascade and the lecture's projector methods."""
