"""Test doubles, named as such."""
