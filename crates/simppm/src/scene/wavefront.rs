//! Line-level checks of Wavefront OBJ and MTL text, run before `tobj`
//! parses it.
//!
//! `tobj` reports what is wrong with a file without saying where, drops
//! what it cannot use in silence (a byte-order mark glued to the first
//! keyword, `usemtl` of a material that does not exist) and panics on some
//! legal MTL (`Kd 0.5`). These checks read the text once, with the same
//! grammar `tobj` uses, and
//! - refuse what `tobj` would refuse, naming the file and the line;
//! - hand `tobj` a corrected copy where the text is legal but `tobj`
//!   would misread it (the byte-order mark removed, one-number colours
//!   spelled out as three, points, lines and faces of fewer than three
//!   vertices blanked out so they cannot become triangles), keeping the
//!   line numbers;
//! - collect warnings for what the renderer leaves out, with line numbers.
//!
//! The copy is made only when something changes: a clean file is parsed
//! from the bytes it was read into.

use crate::error::{Error, Result};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;

/// What [`check_obj`] found.
pub(crate) struct CheckedObj<'a> {
    /// The text for `tobj`.
    pub text: Cow<'a, str>,
    /// Every `usemtl` name with the line it is first used on.
    pub usemtl: BTreeMap<String, usize>,
    /// Whether the file names a material library.
    pub has_mtllib: bool,
    /// What the renderer leaves out of the file.
    pub warnings: Vec<String>,
}

/// The lines, numbered from 1, of text that may have been corrected.
struct Editor<'a> {
    text: &'a str,
    /// The corrected text up to the current line, once a line changed.
    out: Option<String>,
    /// Byte offset of the current line.
    start: usize,
}

impl<'a> Editor<'a> {
    fn new(text: &'a str) -> Self {
        Self {
            text,
            out: None,
            start: 0,
        }
    }

    /// Keeps line `line` (which starts at the current offset) as it is.
    fn keep(&mut self, line: &str) {
        if let Some(out) = &mut self.out {
            out.push_str(line);
            out.push('\n');
        }
    }

    /// Replaces the current line by `with`.
    fn replace(&mut self, with: &str) {
        let out = self.out.get_or_insert_with(|| {
            let mut s = String::with_capacity(self.text.len());
            s.push_str(&self.text[..self.start]);
            s
        });
        out.push_str(with);
        out.push('\n');
    }

    fn finish(self) -> Cow<'a, str> {
        match self.out {
            Some(s) => Cow::Owned(s),
            None => Cow::Borrowed(self.text),
        }
    }
}

/// Splits text into lines as `BufRead::lines` does (`\n` or `\r\n`),
/// calling `f(number, line, editor)` for each with the editor positioned at
/// the line.
fn for_each_line<'a, E>(
    text: &'a str,
    mut f: impl FnMut(usize, &'a str, &mut Editor<'a>) -> std::result::Result<(), E>,
) -> std::result::Result<Cow<'a, str>, E> {
    let mut editor = Editor::new(text);
    let mut offset = 0;
    for (i, raw) in text.split_inclusive('\n').enumerate() {
        editor.start = offset;
        offset += raw.len();
        let line = raw.strip_suffix('\n').unwrap_or(raw);
        let line = line.strip_suffix('\r').unwrap_or(line);
        f(i + 1, line, &mut editor)?;
    }
    Ok(editor.finish())
}

/// The text of a file's bytes: UTF-8, with a leading byte-order mark
/// removed; UTF-16 and bytes that are not UTF-8 are refused with the line.
fn decode<'a>(bytes: &'a [u8], what: &str) -> std::result::Result<&'a str, String> {
    let bytes = bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(bytes);
    if bytes.starts_with(b"\xff\xfe") || bytes.starts_with(b"\xfe\xff") {
        return Err(format!(
            "the {what} file is UTF-16 text: save it as UTF-8 (or ASCII)"
        ));
    }
    std::str::from_utf8(bytes).map_err(|e| {
        let line = 1 + bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count();
        format!("line {line}: not UTF-8 text (is this a text {what} file?)")
    })
}

/// Line numbers for a message: the first few, then how many more.
fn line_list(lines: &[usize]) -> String {
    const SHOWN: usize = 5;
    let mut s = lines
        .iter()
        .take(SHOWN)
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join(", ");
    if lines.len() > SHOWN {
        s.push_str(&format!(" and {} more", lines.len() - SHOWN));
    }
    s
}

/// Counts of one kind of vertex data, and the furthest forward reference.
#[derive(Default)]
struct Elements {
    count: usize,
    /// The largest positive index used, with its line.
    max_ref: Option<(usize, usize)>,
}

/// Checks an OBJ file's bytes (see the module documentation).
pub(crate) fn check_obj<'a>(bytes: &'a [u8], path: &Path) -> Result<CheckedObj<'a>> {
    let err = |message: String| Error::Obj {
        path: path.to_owned(),
        message,
    };
    let text = decode(bytes, "OBJ").map_err(err)?;
    let mut positions = Elements::default();
    let mut texcoords = Elements::default();
    let mut normals = Elements::default();
    let mut usemtl = BTreeMap::new();
    let mut has_mtllib = false;
    let mut short_faces = Vec::new();
    let mut skipped: BTreeMap<&'a str, Vec<usize>> = BTreeMap::new();
    let text = for_each_line(text, |n, line, editor| {
        let mut words = line.split_whitespace();
        let keyword = words.next();
        let at = |what: String| err(format!("line {n}: {what}"));
        let numbers = |words: std::str::SplitWhitespace<'_>, want: usize, what: &str| -> Result<Vec<f32>> {
            let values: Vec<&str> = words.collect();
            if values.len() < want {
                return Err(at(format!("{what} needs {want} numbers, found {}", values.len())));
            }
            values
                .iter()
                .map(|w| match w.parse::<f32>() {
                    Ok(x) if x.is_finite() => Ok(x),
                    Ok(_) => Err(at(format!("{what} has a non-finite number '{w}'"))),
                    Err(_) => Err(at(format!("{what} has '{w}' where a number belongs"))),
                })
                .collect()
        };
        match keyword {
            None => {}
            Some(k) if k.starts_with('#') => {}
            Some("v") => {
                // x y z, then nothing, a weight w, or a colour r g b.
                let v = numbers(words, 3, "vertex")?;
                match v.len() {
                    3 | 6 => {}
                    4 if v[3] != 0.0 => {}
                    4 => return Err(at("vertex has weight 0".into())),
                    _ => {
                        return Err(at(format!(
                            "vertex has {} numbers (x y z, then nothing, a weight or r g b)",
                            v.len()
                        )))
                    }
                }
                positions.count += 1;
            }
            Some("vt") => {
                numbers(words, 2, "texture coordinate")?;
                texcoords.count += 1;
            }
            Some("vn") => {
                numbers(words, 3, "normal")?;
                normals.count += 1;
            }
            Some("f") => {
                let mut vertices = 0;
                for word in words {
                    vertices += 1;
                    let parts: Vec<&str> = word.split('/').collect();
                    if parts.len() > 3 || parts[0].is_empty() {
                        return Err(at(format!(
                            "face vertex '{word}' is not v, v/vt, v//vn or v/vt/vn"
                        )));
                    }
                    for (part, (kind, elements)) in parts.iter().zip([
                        ("vertex", &mut positions),
                        ("texture coordinate", &mut texcoords),
                        ("normal", &mut normals),
                    ]) {
                        if part.is_empty() {
                            continue;
                        }
                        let Ok(index) = part.parse::<i64>() else {
                            return Err(at(format!("face vertex '{word}': '{part}' is not an index")));
                        };
                        if index == 0 {
                            return Err(at(format!(
                                "face vertex '{word}': {kind} index 0 (OBJ indices start at 1)"
                            )));
                        }
                        if index < 0 {
                            // Relative to the elements read so far; unused
                            // texture coordinates and normals are not checked
                            // (as tobj does not).
                            let unused = kind != "vertex" && elements.count == 0;
                            if index.unsigned_abs() > elements.count as u64 && !unused {
                                return Err(at(format!(
                                    "face vertex '{word}': {kind} index {index} reaches before the first \
                                     {kind} ({} read so far)",
                                    elements.count
                                )));
                            }
                        } else if elements.max_ref.is_none_or(|(m, _)| index as u64 > m as u64) {
                            elements.max_ref = Some((usize::try_from(index).unwrap_or(usize::MAX), n));
                        }
                    }
                }
                if vertices < 3 {
                    short_faces.push(n);
                    editor.replace("");
                    return Ok(());
                }
            }
            Some(k @ ("l" | "p" | "curv" | "curv2" | "surf" | "vp")) => {
                skipped.entry(k).or_default().push(n);
                editor.replace("");
                return Ok(());
            }
            Some("mtllib") => has_mtllib = true,
            Some("usemtl") => {
                let name = line.split_once(char::is_whitespace).map_or("", |(_, r)| r.trim());
                if name.is_empty() {
                    return Err(at("usemtl without a material name".into()));
                }
                usemtl.entry(name.to_owned()).or_insert(n);
            }
            Some(_) => {}
        }
        editor.keep(line);
        Ok(())
    })?;
    for (kind, elements) in [
        ("vertex", &positions),
        ("texture coordinate", &texcoords),
        ("normal", &normals),
    ] {
        if let Some((index, line)) = elements.max_ref {
            let unused = kind != "vertex" && elements.count == 0;
            if index > elements.count && !unused {
                return Err(err(format!(
                    "line {line}: face refers to {kind} {index}, but the file has {}",
                    elements.count
                )));
            }
        }
    }
    let mut warnings = Vec::new();
    let name = path.display();
    if !short_faces.is_empty() {
        warnings.push(format!(
            "{name}: dropped {} face(s) of fewer than 3 vertices (line {})",
            short_faces.len(),
            line_list(&short_faces)
        ));
    }
    for (keyword, lines) in &skipped {
        let what = match *keyword {
            "l" => "line elements (l)",
            "p" => "point elements (p)",
            _ => "free-form geometry",
        };
        warnings.push(format!(
            "{name}: ignored {} {what}: only faces are rendered (line {})",
            lines.len(),
            line_list(lines)
        ));
    }
    Ok(CheckedObj {
        text,
        usemtl,
        has_mtllib,
        warnings,
    })
}

/// What [`check_mtl`] found.
#[derive(Debug)]
pub(crate) struct CheckedMtl<'a> {
    /// The text for `tobj`.
    pub text: Cow<'a, str>,
    /// The file of every texture statement (`map_*`, `bump`, `disp`,
    /// `decal`, `refl`, `norm`), read or ignored by the renderer, as
    /// written (relative to the OBJ's directory), in order, repeats
    /// included: inputs of the scene that no output may replace.
    pub maps: Vec<String>,
}

/// Checks an MTL file's bytes; the text for `tobj` and the texture files it
/// names, or a message that starts with the line.
pub(crate) fn check_mtl(bytes: &[u8]) -> std::result::Result<CheckedMtl<'_>, String> {
    let text = decode(bytes, "MTL")?;
    let mut maps = Vec::new();
    let text = for_each_line(text, |n, line, editor| {
        let mut words = line.split_whitespace();
        let keyword = words.next();
        let at = |what: String| format!("line {n}: {what}");
        match keyword {
            Some(key @ ("Ka" | "Kd" | "Ks" | "Ke" | "Tf")) => {
                let values: Vec<&str> = words.collect();
                if matches!(values.first(), Some(&("spectral" | "xyz"))) {
                    return Err(at(format!(
                        "{key} {}: only r g b colours are supported",
                        values[0]
                    )));
                }
                for w in &values {
                    if w.parse::<f32>().is_err() {
                        return Err(at(format!("{key} has '{w}' where a number belongs")));
                    }
                }
                match values.len() {
                    3 => {}
                    // "Kd r" means r r r (tobj would panic on it).
                    1 => {
                        let r = values[0];
                        editor.replace(&format!("{key} {r} {r} {r}"));
                        return Ok(());
                    }
                    k => return Err(at(format!("{key} takes one or three numbers, found {k}"))),
                }
            }
            Some(key @ ("Ns" | "Ni" | "d" | "Tr" | "Pr" | "Pm")) => {
                let value = words.next();
                if value.is_none_or(|w| w.parse::<f32>().is_err()) {
                    return Err(at(format!(
                        "{key} takes a number, found '{}'",
                        value.unwrap_or("")
                    )));
                }
            }
            Some("illum") => {
                let value = words.next();
                if value.is_none_or(|w| w.parse::<u8>().is_err()) {
                    return Err(at(format!(
                        "illum takes an illumination model 0 to 10, found '{}'",
                        value.unwrap_or("")
                    )));
                }
            }
            Some("newmtl") if words.next().is_none() => {
                return Err(at("newmtl without a material name".into()));
            }
            Some(key) if is_map(key) => {
                if words.next().is_none() {
                    return Err(at(format!("{key} without a file name")));
                }
                let rest = &line.trim_start()[key.len()..];
                // The file after the options; past options this reader does
                // not know (a statement the renderer ignores), the last word.
                let file = match parse_map(rest) {
                    Ok(m) => m.file,
                    Err(_) => rest.split_whitespace().last().unwrap_or_default().to_string(),
                };
                maps.push(file);
            }
            _ => {}
        }
        editor.keep(line);
        Ok(())
    })?;
    Ok(CheckedMtl { text, maps })
}

/// Whether an MTL keyword names a texture file (any case: `map_Kd`,
/// `map_Bump`, `MAP_KS`, `bump`, `disp`, `decal`, `refl`, `norm`).
fn is_map(key: &str) -> bool {
    let key = key.to_ascii_lowercase();
    key.starts_with("map_") || matches!(key.as_str(), "bump" | "disp" | "decal" | "refl" | "norm")
}

/// A texture statement of an MTL file (`map_Kd [options] file`), read.
#[derive(Debug, PartialEq)]
pub(crate) struct MapStatement {
    /// The image file, relative to the OBJ's directory.
    pub file: String,
    /// `-clamp on`.
    pub clamp: bool,
    /// `-s u v`: coordinate scale.
    pub scale: [f32; 2],
    /// `-o u v`: coordinate offset.
    pub offset: [f32; 2],
    /// Options read but not modelled.
    pub ignored: Vec<String>,
}

/// Reads the text after `map_Kd`: options (`-clamp on|off`, `-s u [v [w]]`,
/// `-o u [v [w]]`; `-blendu`, `-blendv`, `-bm`, `-boost`, `-cc`,
/// `-imfchan`, `-mm`, `-t`, `-texres`, `-type` are skipped with their
/// arguments and reported), then the file name, which may hold spaces.
pub(crate) fn parse_map(text: &str) -> std::result::Result<MapStatement, String> {
    let mut out = MapStatement {
        file: String::new(),
        clamp: false,
        scale: [1.0; 2],
        offset: [0.0; 2],
        ignored: Vec::new(),
    };
    let mut rest = text.trim();
    // Splits off the next word.
    fn word(s: &str) -> (&str, &str) {
        let s = s.trim_start();
        let end = s.find(char::is_whitespace).unwrap_or(s.len());
        (&s[..end], &s[end..])
    }
    loop {
        let (w, after) = word(rest);
        if !w.starts_with('-') || w.len() < 2 || w[1..].starts_with(|c: char| c.is_ascii_digit()) {
            break;
        }
        rest = after;
        // Up to `max` numbers follow (at least `min`).
        let mut numbers = |min: usize, max: usize| -> std::result::Result<Vec<f32>, String> {
            let mut v = Vec::new();
            while v.len() < max {
                let (n, after) = word(rest);
                match n.parse::<f32>() {
                    Ok(x) if x.is_finite() => {
                        v.push(x);
                        rest = after;
                    }
                    _ => break,
                }
            }
            if v.len() < min {
                return Err(format!("option {w} takes a number"));
            }
            Ok(v)
        };
        match w {
            "-clamp" => {
                let (v, after) = word(rest);
                rest = after;
                out.clamp = match v {
                    "on" => true,
                    "off" => false,
                    _ => return Err(format!("-clamp takes on or off, found '{v}'")),
                };
            }
            "-s" | "-o" => {
                let v = numbers(1, 3)?;
                let uv = [
                    v[0],
                    v.get(1).copied().unwrap_or(if w == "-s" { 1.0 } else { 0.0 }),
                ];
                if w == "-s" {
                    out.scale = uv;
                } else {
                    out.offset = uv;
                }
            }
            "-blendu" | "-blendv" | "-cc" | "-imfchan" | "-type" => {
                let (v, after) = word(rest);
                rest = after;
                out.ignored.push(format!("{w} {v}"));
            }
            "-bm" | "-boost" | "-texres" => {
                numbers(1, 1)?;
                out.ignored.push(w.to_string());
            }
            "-mm" => {
                numbers(2, 2)?;
                out.ignored.push(w.to_string());
            }
            "-t" => {
                numbers(1, 3)?;
                out.ignored.push(w.to_string());
            }
            _ => return Err(format!("unknown option {w}")),
        }
    }
    out.file = rest.trim().to_string();
    if out.file.is_empty() {
        return Err("names no image file".into());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obj(text: &str) -> Result<CheckedObj<'_>> {
        check_obj(text.as_bytes(), Path::new("t.obj"))
    }

    fn obj_error(text: &str) -> String {
        match obj(text) {
            Ok(_) => panic!("accepted {text:?}"),
            Err(e) => e.to_string(),
        }
    }

    const TRIANGLE: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";

    #[test]
    fn clean_text_is_not_copied() {
        let text = format!("{TRIANGLE}f 1 2 3\nf -3 -2 -1\nusemtl a\n");
        let checked = obj(&text).expect("accepted");
        assert!(matches!(checked.text, Cow::Borrowed(_)));
        assert!(checked.warnings.is_empty());
        assert_eq!(checked.usemtl.get("a"), Some(&6));
    }

    #[test]
    fn a_byte_order_mark_is_removed() {
        let text = format!("\u{feff}{TRIANGLE}f 1 2 3\n");
        let checked = obj(&text).expect("accepted");
        assert!(checked.text.starts_with("v 0 0 0\n"));
        let mtl = check_mtl("\u{feff}newmtl a\nKd 1 1 1\n".as_bytes()).expect("accepted");
        assert!(mtl.text.starts_with("newmtl a\n"));
    }

    #[test]
    fn short_faces_points_and_lines_are_blanked_keeping_line_numbers() {
        let text = format!("{TRIANGLE}f 1 2\nl 1 2 3\nf 1\r\nf 1 2 3\n");
        let checked = obj(&text).expect("accepted");
        assert_eq!(checked.text, format!("{TRIANGLE}\n\n\nf 1 2 3\n"));
        let w = checked.warnings.join("\n");
        assert!(
            w.contains("dropped 2 face(s) of fewer than 3 vertices (line 4, 6)"),
            "{w}"
        );
        assert!(
            w.contains("ignored 1 line elements (l)") && w.contains("(line 5)"),
            "{w}"
        );
    }

    #[test]
    fn bad_faces_name_their_line() {
        let e = obj_error(&format!("{TRIANGLE}\nf 1 2 9\n"));
        assert!(
            e.contains("t.obj") && e.contains("line 5: face refers to vertex 9, but the file has 3"),
            "{e}"
        );
        let e = obj_error(&format!("{TRIANGLE}f 1 2 -4\n"));
        assert!(
            e.contains("line 4:") && e.contains("-4 reaches before the first vertex"),
            "{e}"
        );
        let e = obj_error(&format!("{TRIANGLE}f 0 1 2\n"));
        assert!(e.contains("line 4:") && e.contains("index 0"), "{e}");
        let e = obj_error(&format!("{TRIANGLE}f 1 2 x\n"));
        assert!(e.contains("line 4:") && e.contains("'x' is not an index"), "{e}");
        let e = obj_error(&format!("{TRIANGLE}f 1 2 3/1/1/1\n"));
        assert!(e.contains("line 4:"), "{e}");
        let e = obj_error(&format!("{TRIANGLE}vn 0 0 1\nf 1//1 2//1 3//2\n"));
        assert!(
            e.contains("line 5: face refers to normal 2, but the file has 1"),
            "{e}"
        );
        // Texture coordinates that do not exist are not used (tobj ignores them).
        assert!(obj(&format!("{TRIANGLE}f 1/1 2/1 3/1\n")).is_ok());
    }

    #[test]
    fn bad_vertices_name_their_line() {
        let e = obj_error("v 0 0\n");
        assert!(e.contains("line 1: vertex needs 3 numbers, found 2"), "{e}");
        let e = obj_error("v 0 0 0\nv 1 nan 0\n");
        assert!(e.contains("line 2:") && e.contains("non-finite"), "{e}");
        let e = obj_error("v 0 0 0\nv 1 0 z\n");
        assert!(e.contains("line 2:") && e.contains("'z'"), "{e}");
        let e = obj_error("v 0 0 0 0\n");
        assert!(e.contains("weight 0"), "{e}");
        let e = obj_error("v 0 0 0 1 1\n");
        assert!(e.contains("line 1: vertex has 5 numbers"), "{e}");
        let e = obj_error("vn 0 0\n");
        assert!(e.contains("line 1: normal needs 3"), "{e}");
        let e = obj_error("v 0 0 0\nusemtl\n");
        assert!(e.contains("line 2: usemtl without a material name"), "{e}");
    }

    #[test]
    fn text_that_is_not_utf8_names_its_line() {
        let e = check_obj(b"v 0 0 0\nv 1 \xff 0\n", Path::new("t.obj"))
            .err()
            .expect("refused")
            .to_string();
        assert!(e.contains("line 2: not UTF-8"), "{e}");
        let e = check_obj(b"\xff\xfev\x00", Path::new("t.obj"))
            .err()
            .expect("refused")
            .to_string();
        assert!(e.contains("UTF-16"), "{e}");
    }

    #[test]
    fn mtl_colours_of_one_number_become_three_and_bad_values_name_their_line() {
        let fixed = check_mtl(b"newmtl a\nKd 0.5\nKe 1 2 3\n").expect("accepted");
        assert_eq!(fixed.text, "newmtl a\nKd 0.5 0.5 0.5\nKe 1 2 3\n");
        for (text, want) in [
            (
                "newmtl a\nKd 1 2\n",
                "line 2: Kd takes one or three numbers, found 2",
            ),
            ("newmtl a\n\nKe one\n", "line 3: Ke has 'one'"),
            ("newmtl a\nKd spectral x.rfl\n", "line 2: Kd spectral"),
            ("newmtl a\nNi\n", "line 2: Ni takes a number"),
            ("newmtl a\nillum x\n", "line 2: illum takes"),
            ("newmtl\n", "line 1: newmtl without a material name"),
            ("newmtl a\nmap_Kd\n", "line 2: map_Kd without a file name"),
        ] {
            let e = check_mtl(text.as_bytes()).err().unwrap_or_default();
            assert!(e.contains(want), "{text:?}: {e}");
        }
    }

    #[test]
    fn every_texture_statement_names_its_file_read_or_ignored() {
        let text = "newmtl a\nmap_Kd -s 2 2 wood grain.png\nmap_Ks spec.png\nmap_Bump -bm 0.5 b.png\n\
                    bump b2.png\nMAP_KA ka.png\nmap_d d.png\nmap_Ns ns.png\ndisp -mm 0 1 h.png\n\
                    decal dc.png\nrefl -type cube_top top.png\nrefl -type cube_bottom bottom.png\n\
                    norm n.png\nmap_Pr rough.png\nmap_Ke -weird 3 e.png\nKd 1 1 1\n";
        let m = check_mtl(text.as_bytes()).expect("accepted");
        assert_eq!(
            m.maps,
            [
                "wood grain.png",
                "spec.png",
                "b.png",
                "b2.png",
                "ka.png",
                "d.png",
                "ns.png",
                "h.png",
                "dc.png",
                "top.png",
                "bottom.png",
                "n.png",
                "rough.png",
                "e.png"
            ]
        );
        assert!(check_mtl(b"newmtl a\nKd 1 1 1\n").expect("plain").maps.is_empty());
    }

    #[test]
    fn map_statements_read_their_options_and_file() {
        let m = parse_map("-clamp on -s 2 3 1 -o 0.5 -bm 0.3 wood grain.png").expect("test input");
        assert_eq!(m.file, "wood grain.png");
        assert!(m.clamp);
        assert_eq!(m.scale, [2.0, 3.0]);
        assert_eq!(m.offset, [0.5, 0.0]);
        assert_eq!(m.ignored, vec!["-bm".to_string()]);
        assert_eq!(parse_map("  tex.png ").expect("test input").file, "tex.png");
        assert!(parse_map("-clamp maybe a.png")
            .expect_err("an error")
            .contains("-clamp"));
        assert!(parse_map("-s a.png").expect_err("an error").contains("-s"));
        assert!(parse_map("-clamp on").expect_err("an error").contains("no image"));
        assert!(parse_map("-frobnicate a.png")
            .expect_err("an error")
            .contains("-frobnicate"));
    }
}
