//! The substitution grammar of launch's frontends, as launch states it in
//! `launch/share/launch/frontend/grammar.lark` (ros2/launch, rolling, 2024-12): text with
//! `$(NAME ARG ARG ..)` in it, each argument itself text with substitutions in it (nested:
//! `$(find-pkg-share $(var p))`) or, at the outer level, one quoted template (`'..'` or
//! `".."`, in which spaces and parentheses are plain text and the other quote is a plain
//! character). Arguments are separated by one space. A `$`, `(`, `)` or quote right after a
//! backslash is a plain character, and every backslash-escaped character stands for itself
//! (`\$(var x)` is the text `$(var x)`), as `replace_escaped_characters` in launch's
//! `frontend/parse_substitution.py` does to each piece of text. This module only parses;
//! the launch file's walker gives each substitution its value.

/// A piece of a parsed value.
#[derive(Clone, Debug, PartialEq)]
pub enum Part {
    Text(String),
    /// `$(name arg ..)`: each argument is the concatenation of its parts.
    Sub { name: String, args: Vec<Vec<Part>> },
}

#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("bad substitution syntax in '{text}' at character {at}: {why}")]
pub struct SyntaxError {
    pub text: String,
    /// 1-based character position.
    pub at: usize,
    pub why: String,
}

/// Where an argument is: outside quotes, or inside a single- or double-quoted template.
#[derive(Clone, Copy, PartialEq)]
enum Context {
    Unquoted,
    Quoted(char),
}

struct Parser<'a> {
    text: &'a str,
    chars: Vec<char>,
    pos: usize,
    /// Substitutions open around the cursor (bounded: the parser recurses).
    depth: usize,
}

/// How deep substitutions may nest.
const MAX_DEPTH: usize = 32;

/// `\X` stands for `X`, every other character for itself (launch's `replace_escaped_characters`).
fn unescape(raw: &str) -> String {
    let mut out = String::with_capacity(raw.len());
    let mut it = raw.chars();
    while let Some(c) = it.next() {
        match (c, c == '\\') {
            (_, true) => out.push(it.next().unwrap_or('\\')),
            (c, false) => out.push(c),
        }
    }
    out
}

impl Parser<'_> {
    fn fail(&self, why: impl Into<String>) -> SyntaxError {
        SyntaxError { text: self.text.to_string(), at: self.pos + 1, why: why.into() }
    }

    fn peek(&self) -> Option<char> {
        self.chars.get(self.pos).copied()
    }

    /// The character at the cursor, unless a backslash stands right before it.
    fn special(&self, c: char) -> bool {
        self.peek() == Some(c) && (self.pos == 0 || self.chars[self.pos - 1] != '\\')
    }

    fn at_substitution(&self) -> bool {
        self.special('$') && self.chars.get(self.pos + 1) == Some(&'(')
    }

    fn flush(raw: &mut String, parts: &mut Vec<Part>) {
        if !raw.is_empty() {
            parts.push(Part::Text(unescape(raw)));
            raw.clear();
        }
    }

    /// The whole value: text and substitutions; quotes at this level are plain text.
    fn template(&mut self) -> Result<Vec<Part>, SyntaxError> {
        let mut parts = Vec::new();
        let mut raw = String::new();
        while let Some(c) = self.peek() {
            if self.at_substitution() {
                Self::flush(&mut raw, &mut parts);
                parts.push(self.substitution(Context::Unquoted)?);
            } else {
                raw.push(c);
                self.pos += 1;
            }
        }
        Self::flush(&mut raw, &mut parts);
        Ok(parts)
    }

    /// `'..'` or `".."` as one argument: text and substitutions up to the closing quote.
    fn quoted(&mut self, q: char) -> Result<Vec<Part>, SyntaxError> {
        let open = self.pos;
        self.pos += 1;
        let mut parts = Vec::new();
        let mut raw = String::new();
        loop {
            match self.peek() {
                None => {
                    self.pos = open;
                    return Err(self.fail(format!("the quote {q} opened here is not closed")));
                }
                Some(_) if self.special(q) => {
                    self.pos += 1;
                    break;
                }
                Some(_) if self.at_substitution() => {
                    Self::flush(&mut raw, &mut parts);
                    parts.push(self.substitution(Context::Quoted(q))?);
                }
                Some(c) => {
                    raw.push(c);
                    self.pos += 1;
                }
            }
        }
        Self::flush(&mut raw, &mut parts);
        Ok(parts)
    }

    /// `$(NAME)` or `$(NAME ARG ..)`, the cursor on the `$`.
    fn substitution(&mut self, ctx: Context) -> Result<Part, SyntaxError> {
        if self.depth >= MAX_DEPTH {
            return Err(self.fail(format!("substitutions nest deeper than {MAX_DEPTH}")));
        }
        self.depth += 1;
        let r = self.substitution_body(ctx);
        self.depth -= 1;
        r
    }

    fn substitution_body(&mut self, ctx: Context) -> Result<Part, SyntaxError> {
        let open = self.pos;
        self.pos += 2;
        let start = self.pos;
        if !self.peek().is_some_and(|c| c.is_ascii_alphabetic()) {
            return Err(self.fail("expected a substitution name (a letter, then letters, digits, '_' or '-') after '$('"));
        }
        while self.peek().is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
            self.pos += 1;
        }
        let name: String = self.chars[start..self.pos].iter().collect();
        let mut args = Vec::new();
        loop {
            match self.peek() {
                Some(')') => {
                    self.pos += 1;
                    return Ok(Part::Sub { name, args });
                }
                Some(' ') => {
                    self.pos += 1;
                    args.push(self.argument(ctx)?);
                }
                None => {
                    self.pos = open;
                    return Err(self.fail(format!("$({name} .. is not closed with ')'")));
                }
                Some(c) => return Err(self.fail(format!("unexpected '{c}' in $({name} ..) (arguments are separated by one space; write \\{c} for a plain '{c}', or quote the argument)"))),
            }
        }
    }

    /// One argument of a substitution.
    fn argument(&mut self, ctx: Context) -> Result<Vec<Part>, SyntaxError> {
        if ctx == Context::Unquoted {
            if let Some(q) = self.peek().filter(|&c| (c == '\'' || c == '"') && self.special(c)) {
                return self.quoted(q);
            }
        }
        let mut parts = Vec::new();
        let mut raw = String::new();
        while let Some(c) = self.peek() {
            if self.at_substitution() {
                Self::flush(&mut raw, &mut parts);
                parts.push(self.substitution(ctx)?);
                continue;
            }
            let quote_ends = match ctx {
                Context::Unquoted => c == '\'' || c == '"',
                Context::Quoted(q) => c == q,
            };
            if c == ' ' || ((c == '(' || c == ')' || quote_ends) && self.special(c)) {
                break;
            }
            raw.push(c);
            self.pos += 1;
        }
        Self::flush(&mut raw, &mut parts);
        if parts.is_empty() {
            return Err(self.fail("empty argument (arguments are separated by one space; quote an empty one: '')"));
        }
        Ok(parts)
    }
}

/// Parses a launch-file value into text and substitutions.
pub fn parse(text: &str) -> Result<Vec<Part>, SyntaxError> {
    Parser { text, chars: text.chars().collect(), pos: 0, depth: 0 }.template()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(s: &str) -> Part {
        Part::Text(s.into())
    }

    fn sub(name: &str, args: Vec<Vec<Part>>) -> Part {
        Part::Sub { name: name.into(), args }
    }

    /// The cases of launch's `test/launch/frontend/test_substitutions.py`, with its `test`
    /// substitution spelled `var`.
    #[test]
    fn parses_as_launch_frontend_tests_expect() {
        // test_text_only: quotes at the outer level are text.
        assert_eq!(parse("'yes'").unwrap(), [t("'yes'")]);
        assert_eq!(parse("10e4").unwrap(), [t("10e4")]);
        // test_text_with_embedded_substitutions
        assert_eq!(parse("why_$(var asd)_asdasd_$(var bsd)").unwrap(), [t("why_"), sub("var", vec![vec![t("asd")]]), t("_asdasd_"), sub("var", vec![vec![t("bsd")]])]);
        // test_dollar_symbol_not_followed_by_bracket
        assert_eq!(parse("$0 $1").unwrap(), [t("$0 $1")]);
        assert_eq!(parse("$(var '$0 $1')").unwrap(), [sub("var", vec![vec![t("$0 $1")]])]);
        // test_substitution_with_multiple_arguments
        assert_eq!(parse("$(env what heck)").unwrap(), [sub("env", vec![vec![t("what")], vec![t("heck")]])]);
        // test_escaped_characters
        assert_eq!(parse(r"$(env what/\$\(test asd\\\)) 10 10)").unwrap(), [sub("env", vec![vec![t("what/$(test")], vec![t(r"asd\)")]]), t(" 10 10)")]);
        // test_nested_substitutions
        assert_eq!(parse("$(env what/$(var asd) 10) 10 10)").unwrap(), [sub("env", vec![vec![t("what/"), sub("var", vec![vec![t("asd")]])], vec![t("10")]]), t(" 10 10)")]);
        // test_quoted_nested_substitution
        assert_eq!(parse("go_to_$(env WHERE asd)_of_$(env 'something $(var 10)')").unwrap(), [t("go_to_"), sub("env", vec![vec![t("WHERE")], vec![t("asd")]]), t("_of_"), sub("env", vec![vec![t("something "), sub("var", vec![vec![t("10")]])]])]);
        // test_double_quoted_nested_substitution
        assert_eq!(
            parse(r#"$(env "asd_bsd_qsd_$(var \"asd_bds\")" "$(env DEFAULT)_qsd")"#).unwrap(),
            [sub("env", vec![vec![t("asd_bsd_qsd_"), sub("var", vec![vec![t("\"asd_bds\"")]])], vec![sub("env", vec![vec![t("DEFAULT")]]), t("_qsd")]])]
        );
        // test_combining_quotes_nested_substitution: the other quote is a plain character.
        assert_eq!(
            parse("$(env \"asd_bsd_qsd_$(var 'asd_bds')\" '$(env DEFAULT)_qsd')").unwrap(),
            [sub("env", vec![vec![t("asd_bsd_qsd_"), sub("var", vec![vec![t("'asd_bds'")]])], vec![sub("env", vec![vec![t("DEFAULT")]]), t("_qsd")]])]
        );
        // test_env_subst: an empty quoted argument.
        assert_eq!(parse("$(env asd '')").unwrap(), [sub("env", vec![vec![t("asd")], vec![]])]);
        // test_eval_subst: escaped quotes inside a quoted template.
        assert_eq!(parse(r#"$(eval "\'asd\' + \'bsd\'")"#).unwrap(), [sub("eval", vec![vec![t("'asd' + 'bsd'")]])]);
        assert_eq!(parse("").unwrap(), []);
    }

    #[test]
    fn an_escaped_dollar_is_text() {
        assert_eq!(parse(r"cost \$(var x) and $(var x)").unwrap(), [t("cost $(var x) and "), sub("var", vec![vec![t("x")]])]);
        assert_eq!(parse("$(find-pkg-share $(var p))/launch").unwrap(), [sub("find-pkg-share", vec![vec![sub("var", vec![vec![t("p")]])]]), t("/launch")]);
    }

    #[test]
    fn syntax_errors_say_where_and_what() {
        let e = parse("a $(var x").unwrap_err();
        assert_eq!(e.at, 3, "{e}");
        assert!(e.to_string().contains("not closed"), "{e}");
        let e = parse("$(var  x)").unwrap_err();
        assert!(e.to_string().contains("empty argument"), "{e}");
        let e = parse("$(1x)").unwrap_err();
        assert!(e.to_string().contains("substitution name"), "{e}");
        let e = parse("$(eval \"1 + 1)").unwrap_err();
        assert!(e.to_string().contains("quote \" opened here is not closed") && e.at == 8, "{e}");
        let e = parse("$(var a(b))").unwrap_err();
        assert!(e.to_string().contains("unexpected '('"), "{e}");
        let e = parse(&"$(var ".repeat(10_000)).unwrap_err();
        assert!(e.to_string().contains("nest deeper than 32"), "{e}");
    }
}
