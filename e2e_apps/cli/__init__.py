"""Thin command-line entry points: parse, call the public function, write output."""
