"""Finding segmenters: the built-in one and SAM ONNX pairs (``NAME.encoder.onnx`` + ``NAME.decoder.onnx``)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from labeling.errors import BarnlabError, InputError
from labeling.segmenters.base import Segmenter

BUILTIN = "builtin"
ENV_VAR = "BARNLAB_MODELS"
ENCODER_SUFFIX, DECODER_SUFFIX = ".encoder.onnx", ".decoder.onnx"


@dataclass(frozen=True)
class ModelSpec:
    """One model found in a models folder. ``contract`` is None when ``problem`` says why it is unusable."""

    name: str
    contract: str | None
    encoder_path: Path | None
    decoder_path: Path | None
    problem: str | None = None


def models_dir(explicit: str | Path | None = None, default: str | Path | None = None) -> Path | None:
    """The models folder: ``explicit`` (``--models``), else ``$BARNLAB_MODELS``, else the app's ``default``."""
    for candidate in (explicit, os.environ.get(ENV_VAR) or None, default):
        if candidate:
            return Path(candidate).expanduser()
    return None


def existing_models_dir(folder: str | Path) -> Path:
    """``folder`` as a Path; InputError when it is not an existing folder."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(folder, "models folder is missing" if not folder.exists() else "is not a folder")
    return folder


def model_names(folder: str | Path | None) -> list[str]:
    """The names of the SAM pairs in ``folder`` (both halves there), without opening them; [] without a folder."""
    if folder is None or not Path(folder).is_dir():
        return []
    folder = Path(folder)
    return sorted(p.name[:-len(ENCODER_SUFFIX)] for p in folder.glob("*" + ENCODER_SUFFIX)
                  if (folder / (p.name[:-len(ENCODER_SUFFIX)] + DECODER_SUFFIX)).is_file())


def find_models(folder: str | Path | None) -> list[ModelSpec]:
    """SAM pairs in ``folder`` with their contract; lone halves and unknown models carry a ``problem``."""
    from labeling.segmenters.sam_contract import detect_contract, open_session

    if folder is None or not Path(folder).is_dir():
        return []
    folder = Path(folder)
    names = sorted({p.name[:-len(s)] for s in (ENCODER_SUFFIX, DECODER_SUFFIX) for p in folder.glob("*" + s)})
    specs = []
    for name in names:
        encoder, decoder = folder / (name + ENCODER_SUFFIX), folder / (name + DECODER_SUFFIX)
        missing = [p.name for p in (encoder, decoder) if not p.is_file()]
        if missing:
            specs.append(ModelSpec(name, None, encoder if encoder.is_file() else None,
                                   decoder if decoder.is_file() else None, f"{missing[0]} is missing"))
            continue
        try:
            contract = detect_contract(open_session(encoder, optimize=False), open_session(decoder, optimize=False),
                                       encoder, decoder)
            specs.append(ModelSpec(name, contract, encoder, decoder))
        except InputError as exc:
            specs.append(ModelSpec(name, None, encoder, decoder, str(exc)))
    return specs


def load_segmenter(name: str = BUILTIN, models_dir: str | Path | None = None) -> Segmenter:
    """The built-in segmenter, or the SAM pair ``name`` from ``models_dir``."""
    if name == BUILTIN:
        from labeling.segmenters.builtin import BuiltinSegmenter

        return BuiltinSegmenter()
    from labeling.segmenters.onnx_sam import OnnxSamSegmenter

    folder = existing_models_dir(models_dir) if models_dir else None
    if folder is not None:
        encoder, decoder = folder / (name + ENCODER_SUFFIX), folder / (name + DECODER_SUFFIX)
        if encoder.is_file() and decoder.is_file():
            return OnnxSamSegmenter(name, encoder, decoder)
        if encoder.is_file() or decoder.is_file():
            raise InputError(decoder if encoder.is_file() else encoder,
                             f"is missing: segmenter {name!r} needs both {encoder.name} and {decoder.name}")
    found = [s.name for s in find_models(folder) if s.contract] if folder else []
    where = f"in {folder}" if folder else f"(no models folder: choose one or set {ENV_VAR})"
    raise BarnlabError(f"no segmenter named {name!r} {where}; available: {', '.join([BUILTIN, *found])}",
                       setting=None if folder else "models folder")
