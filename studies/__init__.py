"""Studies: the end-to-end pipeline and the ``locfac`` command line (the top of the stack).

``studies.cli`` is the entry point; it only parses and dispatches to functions in the
packages below it.
"""
