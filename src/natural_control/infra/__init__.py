"""Infrastructure: input errors, safe files, the disk cache, what this process may use (memory,
CPUs, disk) and what a request needs, progress bars, and the facts a bug report needs.
"""
