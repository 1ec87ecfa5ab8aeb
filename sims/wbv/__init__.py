"""Whole-body vibration scored as ISO 2631-1 does (no MuJoCo needed).

- :mod:`.iso2631`: frequency weightings, aw, MTVV, VDV, A(8), the EU values and the caution zone.
- :mod:`.accel_record`: seat acceleration records (CSV) in and out.
"""
