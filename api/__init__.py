"""The HTTP service (``api.main:app``) and its Python client (``api.client``).

This package's ``__init__`` imports nothing, so that ``api.client`` and ``api.models`` work
with httpx and pydantic alone.
"""
