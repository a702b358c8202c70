"""Skin stress and force per unit length (owned by the forces engineer)."""
