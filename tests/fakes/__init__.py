"""Test doubles at the project's hardware boundaries."""
