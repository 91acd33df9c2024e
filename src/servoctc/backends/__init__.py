"""Layer 4: numeric backends that evaluate the equations layer's CasADi functions: the
CasADi virtual machine and generated, compiled C.

Imports equations, model and _core; never control or anything above.
"""
