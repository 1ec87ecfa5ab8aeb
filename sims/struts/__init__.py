"""Strut models: from the condition of the four struts to MuJoCo joint properties."""
