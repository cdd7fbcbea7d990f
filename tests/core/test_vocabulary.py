"""audit: the vocabulary's own refusals."""

import pytest

from teachrl.core.vocabulary import VocabularyError, parse_vocabulary

Q = '[[entry]]\nphrase = "{p}"\nkind = "qualifier"\nreward = {r}\n{k}\n'


def test_audit_a_phrase_or_key_given_twice_and_a_huge_reward_are_refused() -> None:
    with pytest.raises(VocabularyError, match="appears twice"):
        parse_vocabulary(Q.format(p="good", r=10, k="") + Q.format(p="Good!", r=5, k=""))
    with pytest.raises(VocabularyError, match="bound twice"):
        parse_vocabulary(
            Q.format(p="good", r=10, k='key = "g"') + Q.format(p="fine", r=5, k='key = "g"')
        )
    for reward in ("1e7", "-1e7"):
        with pytest.raises(VocabularyError, match="finite number within"):
            parse_vocabulary(Q.format(p="good", r=reward, k=""))
