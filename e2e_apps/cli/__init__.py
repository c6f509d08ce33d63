"""Thin command-line entry points: parse, call the public function, write output.

Importing this package changes nothing in the process (no signal handlers): each command's
``main`` (:func:`.common.entry`) turns Ctrl-C into one line and exit code 130, including during the
heavy imports, which every command makes inside its ``main``.
"""
