"""File formats: CGATS.17 / ArgyllCMS .ti3 (:mod:`colorstation.io.cgats`) and compensation outputs."""
