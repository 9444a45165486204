"""A label vocabulary from freeform answers, the paper's way (IV-C).

Each answer completes "The robot ___ the object". Its label is the lemma of
the first verb of the blank (lemminflect: "pushed" -> push, "knocked over" ->
knock, "slid" -> slide); an answer saying nothing happened ("nothing", "did
not move it") is ``nothing``. The vocabulary keeps every label given more
than once, plus ``nothing``; each label's sentence uses its most common
phrasing ("The robot knocked over the object").
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass

import pyarrow as pa
from lemminflect import getAllLemmas, getInflection, getLemma

from affordlake.schemas.tables import LABELS
from affordlake.schemas.vocabulary import NOTHING

PARTICLES = {"over", "down", "up", "away", "off", "around", "along", "aside", "back"}
NEGATIONS = {"not", "didn't", "didnt", "never", "no", "nothing", "wasn't", "failed"}
SUBJECT = ("the", "robot", "arm", "it")
OBJECT = {"the", "object", "it", "item", "thing", "toy", "a", "an"}
AUXILIARIES = {"did", "does", "do", "was", "is", "has", "had", "have", "got", "get", "just"}


@dataclass(frozen=True)
class Normalised:
    label: str  # lemma, e.g. "knock"
    phrase: str  # past tense as written, e.g. "knocked over"


def normalise(freeform: str | None) -> Normalised | None:
    """The label of one freeform answer (None when there is no verb to take)."""
    if not freeform:
        return None
    words = re.findall(r"[a-z']+", freeform.lower())
    while words and words[0] in SUBJECT:
        words = words[1:]
    while words and words[-1] in OBJECT:
        words = words[:-1]
    if not words:
        return None
    negated = words[0] in NEGATIONS and words[0] != "failed"
    if negated or (words[0] in AUXILIARIES and len(words) > 1 and words[1] in NEGATIONS):
        return Normalised(NOTHING, "nothing")
    for i, word in enumerate(words):
        if word in AUXILIARIES or "VERB" not in getAllLemmas(word) and not word.endswith("ed"):
            continue
        lemma = getLemma(word, upos="VERB")[0]
        after = words[i + 1 : i + 3]
        if after and after[0] in OBJECT:  # "knocked it over"
            after = after[1:]
        phrase = f"{word} {after[0]}" if after and after[0] in PARTICLES else word
        return Normalised(lemma, phrase)
    return None


@dataclass
class Derived:
    counts: Counter  # label -> answers
    kept: list[str]  # the vocabulary, in survey order
    sentences: dict[str, str]
    unlabelled: int  # answers with no verb found

    def table(self) -> pa.Table:
        return pa.Table.from_pylist(
            [
                {"label_id": lab, "sentence": self.sentences[lab], "label_order": i}
                for i, lab in enumerate(self.kept)
            ],
            schema=LABELS.schema,
        )


def derive(freeforms: list[str | None], min_count: int = 2) -> Derived:
    """Count labels over ``freeforms``; keep those given at least ``min_count`` times + nothing."""
    counts: Counter = Counter()
    phrases: dict[str, Counter] = {}
    unlabelled = 0
    for text in freeforms:
        found = normalise(text)
        if found is None:
            unlabelled += 1
            continue
        counts[found.label] += 1
        phrases.setdefault(found.label, Counter())[found.phrase] += 1
    kept = [NOTHING] + sorted(
        (lab for lab, n in counts.items() if n >= min_count and lab != NOTHING),
        key=lambda lab: (-counts[lab], lab),
    )
    sentences = {NOTHING: "Nothing happened"}
    for lab in kept[1:]:
        phrase = phrases[lab].most_common(1)[0][0]
        verb, _, particle = phrase.partition(" ")
        past = (getInflection(lab, tag="VBD") or (verb,))[0]
        sentences[lab] = f"The robot {past}{' ' + particle if particle else ''} the object"
    return Derived(counts=counts, kept=kept, sentences=sentences, unlabelled=unlabelled)
