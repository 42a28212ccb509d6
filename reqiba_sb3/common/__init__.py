"""What every layer uses and that knows nothing of REQIBA: errors and value checks, atomic writes, reading
user files within limits, the one YAML reader, lazy package attributes, progress bars and the process set-up
(threads, allocator). Imports nothing else of the package.
"""
