"""The recognition grammar, generated from the vocabulary so an edited vocabulary needs no code.

The grammar is a single JSGF rule with one alternative per phrase. Every word must be in the
pronunciation dictionary; a missing one is reported when the recognizer is built, by name, since
pocketsphinx would otherwise silently drop the phrase.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from teachrl.core.vocabulary import Vocabulary
from teachrl.errors import UserError


class UnknownWordError(UserError):
    """Vocabulary words that the pronunciation dictionary does not know."""

    def __init__(self, words: list[str]) -> None:
        self.words = words
        super().__init__(
            "the speech recognizer has no pronunciation for "
            + ", ".join(repr(w) for w in words)
            + ": use other words in the vocabulary, or add them to the dictionary "
            "(RecognizerConfig.extra_pronunciations, e.g. {'robo': 'R OW B OW'})"
        )


def missing_words(words: Iterable[str], lookup: Callable[[str], str | None]) -> list[str]:
    """The words for which ``lookup`` (word -> phones or None) finds no pronunciation.

    >>> missing_words(["good", "zork"], {"good": "G UH D"}.get)
    ['zork']
    """
    return [w for w in words if not lookup(w)]


def jsgf_grammar(vocabulary: Vocabulary, name: str = "teach", fillers: Iterable[str] = ()) -> str:
    """JSGF text whose public rule accepts exactly one vocabulary phrase.

    >>> from teachrl.core.vocabulary import Vocabulary, Meaning, MeaningKind
    >>> v = Vocabulary([Meaning("good", MeaningKind.QUALIFIER, 10.0),
    ...                 Meaning("move up", MeaningKind.COMMAND)])
    >>> print(jsgf_grammar(v).splitlines()[-1])
    public <phrase> = good | move up;
    >>> print(jsgf_grammar(v, fillers=["yes", "good"]).splitlines()[-1])
    public <phrase> = good | move up | yes;
    """
    phrases = list(vocabulary.phrases)
    # Filler words compete with the phrases in the same search (a garbage model of words a
    # teacher says that mean nothing here); the recognizer rejects an utterance they win.
    alternatives = " | ".join(phrases + [f for f in fillers if f not in phrases])
    return f"#JSGF V1.0;\ngrammar {name};\npublic <phrase> = {alternatives};"
