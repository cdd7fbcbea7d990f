"""Phonetic matching: how well a free phone-loop decode fits each vocabulary phrase.

The phone loop (pocketsphinx's allphone search) writes down what it heard without knowing the
vocabulary, e.g. "OW D" for an espeak-ng "good". Each phrase is scored by a weighted edit distance
between that phone string and the phrase's pronunciations (every dictionary and accent variant),
where the costs are -log probabilities of the model hearing phone b for phone a, of dropping a
phone, or of hearing a phone that is not there. The costs were counted by aligning the phone-loop
output of the tuning corpus (the first six espeak-ng voices of ``corpus.TUNING_VOICES``,
130/160/190 wpm, clean and 20 dB noise) with the true phrases' pronunciations (three rounds of
re-alignment; counting them again on all 18 tuning voices did not help the rescorer); they are
about phones, not phrases, so an edited vocabulary uses them as they are.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

#: Cost of a substitution or a deletion never seen in the tuning corpus (its cap).
MAX_COST = 4.0
#: Phone-loop tokens that are not phones (silence and noise fillers).
FILLERS = frozenset({"SIL", "+NSN+", "+SPN+", "+BREATH+", "+COUGH+", "+UM+", "+UH+", "+SMACK+"})

#: Cost of hearing phone b for phone a, keyed "a b" (seen at least twice).
SUBSTITUTION: dict[str, float] = {
    "AA AH": 2.84,
    "AA AO": 3.51,
    "AA L": 0.99,
    "AE AA": 2.11,
    "AE AW": 4.0,
    "AE AY": 2.95,
    "AE EH": 1.27,
    "AE UW": 4.0,
    "AH AY": 4.0,
    "AH DH": 4.0,
    "AH G": 4.0,
    "AH IH": 3.13,
    "AH N": 4.0,
    "AH OW": 2.34,
    "AH UH": 4.0,
    "AH W": 4.0,
    "AH Z": 3.2,
    "AW L": 2.93,
    "AW OW": 1.16,
    "AW UW": 1.85,
    "AY EY": 3.59,
    "AY IH": 3.59,
    "AY IY": 3.87,
    "AY N": 3.59,
    "AY NG": 4.0,
    "AY OY": 1.86,
    "AY UW": 4.0,
    "AY Y": 3.87,
    "B IH": 3.01,
    "B L": 3.59,
    "B M": 2.91,
    "B N": 3.41,
    "B V": 2.51,
    "D B": 3.74,
    "D EH": 4.0,
    "D F": 4.0,
    "D G": 4.0,
    "D HH": 4.0,
    "D IH": 4.0,
    "D R": 4.0,
    "D S": 3.92,
    "D T": 2.83,
    "D TH": 4.0,
    "D UW": 4.0,
    "D V": 1.97,
    "D Z": 4.0,
    "DH AA": 4.0,
    "DH AY": 4.0,
    "DH B": 3.99,
    "DH F": 3.59,
    "DH HH": 3.31,
    "DH L": 2.18,
    "DH M": 1.18,
    "DH N": 3.77,
    "DH P": 4.0,
    "DH V": 2.75,
    "EH AE": 1.9,
    "EH AH": 3.19,
    "EH AW": 3.19,
    "EH EY": 2.4,
    "EH IH": 2.3,
    "EH IY": 2.75,
    "EH UW": 1.81,
    "ER AE": 4.0,
    "ER AH": 1.96,
    "ER EH": 3.99,
    "ER OW": 3.59,
    "ER OY": 3.44,
    "ER R": 3.77,
    "ER UH": 1.61,
    "ER UW": 3.31,
    "EY IY": 1.51,
    "EY OY": 2.97,
    "F B": 4.0,
    "F S": 3.87,
    "F T": 2.43,
    "F TH": 1.63,
    "G B": 3.59,
    "G D": 3.01,
    "G DH": 2.57,
    "G HH": 3.59,
    "G T": 4.0,
    "HH D": 4.0,
    "HH F": 4.0,
    "HH G": 2.29,
    "HH K": 3.37,
    "HH P": 2.43,
    "HH T": 2.11,
    "HH TH": 1.86,
    "IH EY": 2.3,
    "IH IY": 0.72,
    "IY AH": 3.19,
    "IY EY": 1.73,
    "IY NG": 4.0,
    "K B": 4.0,
    "K D": 4.0,
    "K F": 4.0,
    "K HH": 4.0,
    "K P": 4.0,
    "K T": 2.5,
    "K TH": 4.0,
    "L AA": 4.0,
    "L M": 3.79,
    "L OW": 2.62,
    "L UH": 4.0,
    "L UW": 3.9,
    "L W": 4.0,
    "M L": 1.45,
    "N D": 4.0,
    "N DH": 4.0,
    "N EH": 4.0,
    "N EY": 4.0,
    "N IY": 3.65,
    "N M": 2.74,
    "N NG": 4.0,
    "N R": 4.0,
    "N UH": 3.65,
    "N UW": 3.4,
    "N Y": 4.0,
    "OW L": 3.05,
    "OW M": 3.13,
    "OW T": 4.0,
    "OW UW": 2.92,
    "P AO": 2.91,
    "P B": 1.92,
    "P D": 4.0,
    "P DH": 2.44,
    "P F": 4.0,
    "P G": 3.59,
    "P K": 2.57,
    "P L": 4.0,
    "P T": 3.01,
    "P TH": 3.41,
    "P V": 2.73,
    "R ER": 1.45,
    "R L": 4.0,
    "R M": 2.23,
    "R OW": 4.0,
    "R UW": 2.71,
    "R W": 4.0,
    "S F": 3.04,
    "S TH": 2.69,
    "S Z": 3.9,
    "T AO": 4.0,
    "T D": 2.67,
    "T DH": 2.59,
    "T F": 3.77,
    "T G": 4.0,
    "T K": 3.53,
    "T P": 3.43,
    "T S": 4.0,
    "T TH": 1.06,
    "T V": 2.98,
    "T Z": 4.0,
    "UH L": 0.99,
    "UW IH": 4.0,
    "UW OW": 4.0,
    "UW UH": 2.83,
    "V B": 4.0,
    "V F": 3.81,
    "V M": 1.88,
    "V W": 4.0,
    "W F": 4.0,
    "W L": 2.22,
    "W N": 4.0,
    "W OY": 2.4,
    "W TH": 4.0,
    "W UW": 3.99,
    "Y B": 3.99,
    "Y D": 3.6,
    "Y IY": 1.95,
    "Z T": 2.45,
    "Z TH": 2.31,
    "Z V": 1.51,
}

#: Cost of the phone loop missing phone a.
DELETION: dict[str, float] = {
    "AA": 1.15,
    "AH": 0.69,
    "AO": 0.91,
    "AY": 4.0,
    "B": 0.68,
    "D": 0.78,
    "DH": 1.66,
    "EH": 2.75,
    "ER": 2.68,
    "F": 0.86,
    "G": 0.28,
    "HH": 1.5,
    "IH": 2.84,
    "IY": 2.33,
    "K": 1.19,
    "L": 1.79,
    "M": 0.78,
    "N": 0.94,
    "OW": 3.89,
    "P": 1.63,
    "R": 1.05,
    "S": 1.0,
    "T": 3.01,
    "UW": 3.51,
    "V": 0.29,
    "W": 3.31,
    "Y": 0.65,
    "Z": 1.0,
}

#: Cost of the phone loop hearing phone b that is not in the phrase.
INSERTION: dict[str, float] = {
    "AA": 2.78,
    "AH": 1.91,
    "AO": 2.71,
    "AY": 4.0,
    "D": 2.85,
    "EH": 3.58,
    "ER": 2.07,
    "EY": 3.95,
    "F": 4.0,
    "G": 4.0,
    "HH": 4.0,
    "IH": 3.75,
    "IY": 2.43,
    "K": 3.58,
    "L": 2.18,
    "M": 2.71,
    "N": 4.0,
    "NG": 4.0,
    "OW": 4.0,
    "OY": 4.0,
    "P": 4.0,
    "R": 4.0,
    "TH": 4.0,
    "UH": 4.0,
    "UW": 4.0,
    "V": 3.95,
}


def phones_heard(hypstr: str) -> tuple[str, ...]:
    """The phones of a phone-loop hypothesis, without silence and fillers."""
    return tuple(t for t in hypstr.split() if t not in FILLERS)


def distance(reference: Sequence[str], heard: Sequence[str]) -> float:
    """Weighted edit distance from a pronunciation to the heard phones (0 when identical)."""
    ins = [INSERTION.get(b, MAX_COST) for b in heard]
    prev = [0.0]
    for c in ins:
        prev.append(prev[-1] + c)
    for a in reference:
        dele = DELETION.get(a, MAX_COST)
        row = [prev[0] + dele]
        for j, b in enumerate(heard):
            sub = 0.0 if a == b else SUBSTITUTION.get(f"{a} {b}", MAX_COST)
            row.append(min(prev[j] + sub, prev[j + 1] + dele, row[j] + ins[j]))
        prev = row
    return prev[-1]


def phrase_distance(pronunciations: Iterable[Sequence[str]], heard: Sequence[str]) -> float:
    """The distance of the best-fitting pronunciation of a phrase."""
    return min(distance(p, heard) for p in pronunciations)
