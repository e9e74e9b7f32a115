//! The oscillator's generated modelDescription.xml gives each parameter exactly its declared
//! range as `min`/`max`, and nothing else does.

use fmi2::Model;
use oscillator::Oscillator;

/// The declarations of `fmus/oscillator/src/lib.rs`, written out: (name, min, max) as the XML
/// must give them (`min > 0` is the smallest positive double, 5e-324).
const DECLARED: &[(&str, Option<&str>, Option<&str>)] = &[
    ("m", Some("5e-324"), None),
    ("k", Some("0"), Some("1000000000000")),
    ("c", Some("0"), Some("1000000000000")),
    ("x0", None, None),
    ("v0", None, None),
    ("k_c", Some("0"), Some("1000000000000")),
    ("c_c", Some("0"), Some("1000000000000")),
];

/// The value of attribute `attr` in the element text `el`, if present.
fn attribute<'a>(el: &'a str, attr: &str) -> Option<&'a str> {
    let key = format!(" {attr}=\"");
    let at = el.find(&key)? + key.len();
    Some(&el[at..at + el[at..].find('"')?])
}

#[test]
fn the_xml_min_and_max_are_the_declared_ones() {
    let table = Oscillator::variables(None).unwrap();
    let xml = fmi2::xml::model_description(&Oscillator::info(), &table).unwrap();
    let mut seen = Vec::new();
    for sv in xml.split("<ScalarVariable").skip(1) {
        let sv = &sv[..sv.find("</ScalarVariable>").unwrap()];
        let name = attribute(sv, "name").unwrap();
        let ty = &sv[sv.find('>').unwrap() + 1..];
        let (min, max) = (attribute(ty, "min"), attribute(ty, "max"));
        if attribute(sv, "causality") == Some("parameter") {
            let d = DECLARED
                .iter()
                .find(|d| d.0 == name)
                .unwrap_or_else(|| panic!("parameter {name} is not in DECLARED"));
            assert_eq!((min, max), (d.1, d.2), "{name}");
            seen.push(name.to_string());
        } else {
            assert_eq!((min, max), (None, None), "{name} is not a parameter");
        }
    }
    assert_eq!(seen.len(), DECLARED.len(), "{seen:?}");
    // The XML bound and the check agree at the edge: the smallest positive mass is accepted.
    let m = table.get(table.vr("m").unwrap()).unwrap();
    assert_eq!(m.out_of_range(5e-324), None);
    assert!(m.out_of_range(0.0).is_some());
}
