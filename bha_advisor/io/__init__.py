"""The file system, safely: inputs opened only as bounded regular files, plain decimal numbers
read from text, outputs written atomically.

Layer rule: imports only ``errors`` and the standard library.
"""
