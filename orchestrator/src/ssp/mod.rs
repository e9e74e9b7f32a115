//! SSP 1.0 (System Structure and Parameterization, Modelica Association) in and out
//! (docs/cosim.md, "SSP"): an `.ssp` archive or an unpacked `.ssd` is translated into a
//! [`SystemFile`](crate::system::SystemFile) and checked by
//! [`System::from_spec`](crate::system::System::from_spec) like any JSON description, so an SSP
//! system obeys exactly the same rules; [`write::export`] writes a JSON system as an `.ssp`.
//!
//! - `read`: the SSD (and referenced `.ssv` files) to a `SystemFile`;
//! - `write`: a loaded JSON system to `SystemStructure.ssd` and `resources/*.fmu` in a zip.
//!
//! What SSP cannot say (step size, coupling algorithm, iteration settings, output) travels in an
//! `ssc:Annotation` of type [`ANNOTATION_TYPE`] holding the JSON of `master` and `output`.

pub mod read;
pub mod write;

use std::path::Path;

use anyhow::{Result, anyhow, bail};

pub use read::{Unpacked, load, translate};
pub use write::export;

/// Namespace of the system structure description (`ssd:`).
pub const NS_SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
/// Namespace of the common types (`ssc:`).
pub const NS_SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
/// Namespace of parameter values (`ssv:`).
pub const NS_SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
/// `type` of our annotation.
pub const ANNOTATION_TYPE: &str = "org.crosswind.cosim";
/// Namespace of the one element inside our annotation: `ssc:Annotation` admits elements of any
/// namespace (processed laxly), not bare text, so the JSON sits in an element of our own.
pub const NS_COSIM: &str = "urn:org.crosswind.cosim";
/// The component type of an FMU.
pub const FMU_TYPE: &str = "application/x-fmu-sharedlibrary";

/// Whether `path` names an SSP system (`.ssp` archive or `.ssd` file), by its extension.
pub fn is_ssp(path: &Path) -> bool {
    matches!(
        path.extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref(),
        Some("ssp" | "ssd")
    )
}

/// One XML element with its namespace resolved, for reading SSD and SSV files.
#[derive(Debug, Clone, Default)]
pub(crate) struct Node {
    /// Namespace URI ("" when none).
    pub ns: String,
    /// Local name.
    pub name: String,
    /// Unprefixed attributes (SSP uses no prefixed ones) by name, in document order.
    pub attrs: Vec<(String, String)>,
    pub children: Vec<Node>,
    /// Character data directly inside (text and CDATA), entities resolved.
    pub text: String,
    /// 1-based line of the start tag, for messages.
    pub line: usize,
}

impl Node {
    pub fn attr(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    pub fn is(&self, ns: &str, name: &str) -> bool {
        self.ns == ns && self.name == name
    }

    /// The children named `ns:name`.
    pub fn all<'a>(&'a self, ns: &'a str, name: &'a str) -> impl Iterator<Item = &'a Node> {
        self.children.iter().filter(move |c| c.is(ns, name))
    }

    /// The one child `ns:name`, if any; two are an error.
    pub fn one(&self, ns: &str, name: &str) -> Result<Option<&Node>> {
        let mut it = self.children.iter().filter(|c| c.is(ns, name));
        let first = it.next();
        if let Some(second) = it.next() {
            bail!(
                "line {}: <{}> has more than one <{name}> (second at line {})",
                self.line,
                self.name,
                second.line
            );
        }
        Ok(first)
    }
}

fn line_of(text: &str, pos: u64) -> usize {
    let end = (pos as usize).min(text.len());
    text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// Parses an XML document into a tree of [`Node`]s with namespaces resolved. A document type
/// declaration is refused (no entity expansion of untrusted input), as for model descriptions.
pub(crate) fn parse_xml(text: &str) -> Result<Node> {
    use quick_xml::events::{BytesStart, Event};
    let mut reader = quick_xml::Reader::from_str(text);
    // The stack of open elements, each with the namespace prefixes in scope at it.
    let mut stack: Vec<(Node, Vec<(String, String)>)> = Vec::new();
    let mut root: Option<Node> = None;
    let open = |e: &BytesStart<'_>,
                scope: &[(String, String)],
                line: usize|
     -> Result<(Node, Vec<(String, String)>)> {
        let mut scope = scope.to_vec();
        let mut attrs = Vec::new();
        for a in e.attributes() {
            let a = a.map_err(|err| anyhow!("line {line}: malformed attribute: {err}"))?;
            let key = a.key.as_ref().to_string();
            let value = a
                .normalized_value(quick_xml::XmlVersion::Implicit1_0)
                .map_err(|err| anyhow!("line {line}: attribute {key}: {err}"))?
                .into_owned();
            if key == "xmlns" {
                scope.push((String::new(), value));
            } else if let Some(p) = key.strip_prefix("xmlns:") {
                scope.push((p.to_string(), value));
            } else if !key.contains(':') {
                attrs.push((key, value));
            }
        }
        let qname = e.name().as_ref().to_string();
        let (prefix, local) = match qname.split_once(':') {
            Some((p, l)) => (p.to_string(), l.to_string()),
            None => (String::new(), qname.clone()),
        };
        let ns = match scope.iter().rev().find(|(p, _)| *p == prefix) {
            Some((_, uri)) => uri.clone(),
            None if prefix.is_empty() => String::new(),
            None => bail!("line {line}: <{qname}> uses the undeclared namespace prefix {prefix:?}"),
        };
        Ok((
            Node {
                ns,
                name: local,
                attrs,
                line,
                ..Node::default()
            },
            scope,
        ))
    };
    loop {
        let line = line_of(text, reader.buffer_position());
        let event = reader
            .read_event()
            .map_err(|e| anyhow!("not well-formed XML near line {line}: {e}"))?;
        match event {
            Event::Eof => break,
            Event::DocType(_) => {
                bail!("line {line}: a document type declaration is not allowed")
            }
            Event::Start(e) => {
                let scope = stack.last().map(|(_, s)| s.as_slice()).unwrap_or(&[]);
                let opened = open(&e, scope, line)?;
                stack.push(opened);
            }
            Event::Empty(e) => {
                let scope = stack.last().map(|(_, s)| s.as_slice()).unwrap_or(&[]);
                let (node, _) = open(&e, scope, line)?;
                match stack.last_mut() {
                    Some((parent, _)) => parent.children.push(node),
                    None if root.is_none() => root = Some(node),
                    None => bail!("line {line}: a second root element"),
                }
            }
            Event::End(_) => {
                let (node, _) = stack
                    .pop()
                    .ok_or_else(|| anyhow!("line {line}: unbalanced end tag"))?;
                match stack.last_mut() {
                    Some((parent, _)) => parent.children.push(node),
                    None if root.is_none() => root = Some(node),
                    None => bail!("line {line}: a second root element"),
                }
            }
            Event::Text(t) => {
                if let Some((n, _)) = stack.last_mut() {
                    n.text.push_str(&t.xml10_content());
                }
            }
            Event::CData(t) => {
                if let Some((n, _)) = stack.last_mut() {
                    n.text.push_str(&t.xml10_content());
                }
            }
            Event::GeneralRef(r) => {
                let c = match r.as_ref() {
                    "lt" => '<',
                    "gt" => '>',
                    "amp" => '&',
                    "apos" => '\'',
                    "quot" => '"',
                    other => r
                        .resolve_char_ref()
                        .ok()
                        .flatten()
                        .ok_or_else(|| anyhow!("line {line}: undefined entity &{other};"))?,
                };
                if let Some((n, _)) = stack.last_mut() {
                    n.text.push(c);
                }
            }
            _ => {}
        }
    }
    if !stack.is_empty() {
        bail!(
            "the document ends inside <{}>",
            stack[stack.len() - 1].0.name
        );
    }
    root.ok_or_else(|| anyhow!("no root element"))
}

/// `s` escaped for an XML attribute value or text.
pub(crate) fn esc(s: &str) -> String {
    quick_xml::escape::escape(s).into_owned()
}
