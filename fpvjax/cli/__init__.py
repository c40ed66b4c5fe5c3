"""Command line interface (``fpvjax``)."""

from ._main import build_parser as build_parser, main as _main


def main(argv=None) -> int:
    raise SystemExit(_main(argv))
