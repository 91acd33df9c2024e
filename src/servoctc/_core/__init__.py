"""Layer 0: errors, validators, status codes, fast CasADi calls and JSON-safe conversion.

Imports nothing from servoctc; every other layer may import it.
"""
