"""Every command line's --help shows each option's default (where it has one)."""
import argparse
import importlib

import pytest

CLIS = ('sim', 'analyze', 'bag', 'mc')


def _parsers(parser, name):
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub, p in action.choices.items():
                yield from _parsers(p, f'{name} {sub}')


@pytest.mark.parametrize('cli', CLIS)
def test_help_shows_the_defaults(cli):
    parser = importlib.import_module(f'ringgyro_ros.cli.{cli}').build_parser()
    problems = []
    for name, p in _parsers(parser, f'ringgyro_{cli}'):
        text = ' '.join(p.format_help().split())
        for action in p._actions:
            default = action.default
            if (isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)) or default is None
                    or default is False or default == [] or default == argparse.SUPPRESS):
                continue
            helped = ' '.join((action.help or '').split())
            if f'(default: {default})' not in text and 'default' not in helped.lower():
                problems.append(f'{name} {"/".join(action.option_strings) or action.dest}: default {default!r} '
                                'not shown')
    assert not problems, '\n' + '\n'.join(problems)


def test_a_zero_default_is_shown():
    text = ' '.join(importlib.import_module('ringgyro_ros.cli.analyze').build_parser().format_help().split())
    assert '(default: 0.0)' in text          # --rrw
