//! Every floating-point field of the project's own messages names its unit: a trailing
//! comment that starts with a bracketed unit, `float64 x  # [m] ...` (`[1]` for a pure number).
//! Users of `ros2 topic echo` and of the bags see only the `.msg` files.

#[test]
fn every_float_field_names_its_unit() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("msg");
    let mut missing = Vec::new();
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("msg") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        for (k, line) in text.lines().enumerate() {
            let (decl, comment) = match line.find('#') {
                Some(i) => (&line[..i], Some(line[i + 1..].trim())),
                None => (line, None),
            };
            let mut words = decl.split_whitespace();
            let (Some(ty), Some(name)) = (words.next(), words.next()) else { continue };
            if !ty.starts_with("float") || name.contains('=') {
                continue;
            }
            seen += 1;
            let unit = comment.and_then(|c| c.strip_prefix('[')).and_then(|c| c.split_once(']')).map(|(u, _)| u.trim());
            if !unit.is_some_and(|u| !u.is_empty()) {
                missing.push(format!("{}:{}: {}", path.file_name().unwrap().to_string_lossy(), k + 1, line.trim()));
            }
        }
    }
    assert!(seen >= 20, "only {seen} float fields found in {}", dir.display());
    assert!(missing.is_empty(), "float fields without a [unit] comment:\n{}", missing.join("\n"));
}
