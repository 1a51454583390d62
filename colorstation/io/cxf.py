"""X-Rite CxF3 reader: spectral reflectances of paints and materials (instruments.md §6).

Reads ``cc:CxF/cc:Resources/cc:ObjectCollection/cc:Object`` elements in
the CxF3 core namespace. Each ``ReflectanceSpectrum`` is a whitespace list
of values starting at its ``StartWL``; the increment comes from the
referenced ``ColorSpecification/MeasurementSpec/WavelengthRange`` (or a
``WavelengthRange`` directly under ``ColorSpecification``, as ArgyllCMS
``cxf2ti3`` accepts). Values are reflectance factors with 100 % = 1.0; a
file whose values run higher is rescaled the way ``cxf2ti3`` guesses
(maximum above 160: 0–255, above 10: percent) and says so in ``warnings``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from colorstation.errors import SpectrumError
from colorstation.spectra import Spectrum, validate_samples

CXF3_NS = "http://colorexchangeformat.com/CxF3-core"
CXF2_NS = "http://colorexchangeformat.com/v2"
_N = {"cc": CXF3_NS}


@dataclass(frozen=True)
class CxfSample:
    """One spectrum of a CxF3 object.

    Attributes
    ----------
    name : str
        The object's ``Name`` (its ``Id`` when unnamed).
    object_id, object_type : str
    measurement_type : str
        ``Spectrum_Reflectance`` etc., from the colour specification ("" if absent).
    spectrum : Spectrum
        Reflectance 0…1 (``kind="reflectance"``) on the file's wavelengths.
    """

    name: str
    object_id: str
    object_type: str
    measurement_type: str
    spectrum: Spectrum


@dataclass(frozen=True)
class CxfFile:
    """The samples of a file and what the reader had to assume."""

    samples: tuple[CxfSample, ...]
    warnings: tuple[str, ...]


def _number_attr(element, name: str, source: str, where: str) -> float:
    text = element.get(name)
    try:
        return float(text)
    except (TypeError, ValueError):
        raise SpectrumError(
            f"{name}={text!r} is not a number", file=source, key=where, expected=f"a wavelength in nm in {name}"
        ) from None


def _specifications(root, source: str) -> dict[str, tuple[float | None, float | None, str] | SpectrumError]:
    """ColorSpecification Id → (StartWL, Increment, MeasurementType), or the error of a malformed range."""
    specs = {}
    for cs in root.iterfind(".//cc:ColorSpecification", _N):
        key = cs.get("Id", "")
        rng = cs.find("cc:MeasurementSpec/cc:WavelengthRange", _N)
        if rng is None:
            rng = cs.find("cc:WavelengthRange", _N)
        mtype = (cs.findtext("cc:MeasurementSpec/cc:MeasurementType", default="", namespaces=_N) or "").strip()
        if rng is None:
            specs[key] = (None, None, mtype)
        else:
            where = f"ColorSpecification {key!r} WavelengthRange"
            try:
                specs[key] = (
                    _number_attr(rng, "StartWL", source, where) if rng.get("StartWL") else None,
                    _number_attr(rng, "Increment", source, where),
                    mtype,
                )
            except SpectrumError as exc:  # raised for the spectra that use it, not for the whole file
                specs[key] = exc
    return specs


def _scaled(values: np.ndarray, name: str, warnings: list[str]) -> np.ndarray:
    peak = float(values.max()) if values.size else 0.0
    if peak > 160:
        warnings.append(f"{name}: values up to {peak:g}, read as 0–255")
        return values / 255.0
    if peak > 10:
        warnings.append(f"{name}: values up to {peak:g}, read as percent")
        return values / 100.0
    return values


def read_cxf(path: str | Path) -> CxfFile:
    """Read every ``ReflectanceSpectrum`` of a CxF3 file.

    Raises
    ------
    SpectrumError
        Not XML, not CxF3 (CxF2 is named as such), or no usable reflectance
        spectrum at all (e.g. only Lab values; the first object's problem
        when every spectrum is broken). A broken object among good ones (no
        colour specification or increment, a non-number) is skipped and
        named in ``warnings``.
    """
    path = Path(path)
    source = str(path)
    try:
        root = ET.parse(path).getroot()
    except FileNotFoundError:
        raise SpectrumError("file not found", file=path, expected="a CxF3 file") from None
    except ET.ParseError as exc:
        raise SpectrumError(f"not well-formed XML ({exc})", file=path, expected="a CxF3 XML file") from None
    if root.tag == f"{{{CXF2_NS}}}CxF":
        raise SpectrumError(
            "this is CxF2, not CxF3", file=path, key="CxF", expected=f"the CxF3 namespace {CXF3_NS} (re-export as CxF3)"
        )
    if root.tag != f"{{{CXF3_NS}}}CxF":
        raise SpectrumError(
            f"root element is {root.tag!r}", file=path, key="root", expected=f"CxF in the namespace {CXF3_NS}"
        )
    specs = _specifications(root, source)
    samples, warnings, without, bad = [], [], [], []
    for obj in root.iterfind(".//cc:ObjectCollection/cc:Object", _N):
        oid = obj.get("Id", "")
        name = obj.get("Name") or oid or f"object {len(samples) + len(without) + len(bad) + 1}"
        spectra = obj.findall("cc:ColorValues/cc:ReflectanceSpectrum", _N)
        if not spectra:
            without.append(name)
        for k, element in enumerate(spectra):
            label = name if len(spectra) == 1 else f"{name} ({element.get('Name') or k + 1})"
            try:  # one broken object does not cost the file's other spectra
                samples.append(_sample(element, label, obj, specs, source, warnings))
            except SpectrumError as exc:
                bad.append(exc)
    if not samples and bad:
        raise bad[0]
    if not samples:
        raise SpectrumError(
            "no spectra: no object has a ReflectanceSpectrum (the file holds only Lab, XYZ or device values)",
            file=path,
            key="ObjectCollection",
            expected="a CxF3 export with spectral reflectance (an on-object measurement with a spectrophotometer)",
        )
    if without:
        warnings.append(f"{len(without)} objects without a spectrum skipped: " + ", ".join(without[:5]))
    warnings += [f"skipped: {exc}" for exc in bad]
    return CxfFile(tuple(samples), tuple(warnings))


def _sample(element, label: str, obj, specs, source: str, warnings: list[str]) -> CxfSample:
    """One ``ReflectanceSpectrum`` as a sample; SpectrumError naming the object when it is unusable."""
    where = f"Object {label!r} ReflectanceSpectrum"
    ref = element.get("ColorSpecification", "")
    if ref not in specs:
        raise SpectrumError(
            f"ColorSpecification {ref!r} is not defined",
            file=source,
            key=where,
            expected="an Id of a ColorSpecification in ColorSpecificationCollection",
        )
    if isinstance(specs[ref], SpectrumError):
        bad = specs[ref]
        raise SpectrumError(bad.message, file=source, key=f"{where}, {bad.key}", expected=bad.expected)
    spec_start, increment, mtype = specs[ref]
    if increment is None:
        raise SpectrumError(
            f"ColorSpecification {ref!r} has no WavelengthRange",
            file=source,
            key=where,
            expected="MeasurementSpec/WavelengthRange with an Increment",
        )
    start = _number_attr(element, "StartWL", source, where) if element.get("StartWL") else spec_start
    if start is None:
        raise SpectrumError("no StartWL", file=source, key=where, expected="StartWL on the spectrum")
    try:
        values = np.array([float(t) for t in (element.text or "").split()])
    except ValueError:
        raise SpectrumError(
            "spectrum holds a non-number", file=source, key=where, expected="whitespace-separated numbers"
        ) from None
    values = _scaled(values, label, warnings)
    w, v = validate_samples(start + increment * np.arange(values.size), values, source=source, key=where)
    spectrum = Spectrum(w, v, "reflectance", f"{source}#{label}")
    return CxfSample(label, obj.get("Id", ""), obj.get("ObjectType", ""), mtype, spectrum)
