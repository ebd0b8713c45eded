//! `$(eval EXPR)`: launch hands EXPR to Python's `eval` and the result to `str()`
//! (`launch/substitutions/python_expression.py`, `PythonExpression.perform`). Here a safe
//! evaluator of the Python subset launch files use: int, float, string and boolean literals
//! (`True`, `False`), lists and tuples, `+ - * / // % **`, comparisons (chained, as Python
//! chains them), `in` / `not in`, `and` / `or` / `not` (returning an operand, as Python's do),
//! `X if C else Y` and parentheses, with Python's results (`7 / 2` is `3.5`, `-7 // 2` is `-4`,
//! `str(0.1 + 0.2)` is `0.30000000000000004`). Names, calls, attributes, indexing and
//! anything else are refused: nothing a launch file says runs code.

use std::cmp::Ordering;

#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct EvalError(pub String);

fn fail<T>(why: impl Into<String>) -> Result<T, EvalError> {
    Err(EvalError(why.into()))
}

#[derive(Clone, Debug, PartialEq)]
enum Value {
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    /// A list (`[..]`) or a tuple (`(.., ..)`).
    Seq(Vec<Value>, bool),
}

#[derive(Clone, Debug, PartialEq)]
enum Token {
    Int(i64),
    Float(f64),
    Str(String),
    Name(String),
    Op(&'static str),
}

const OPS: [&str; 20] = ["**", "//", "==", "!=", "<=", ">=", "+", "-", "*", "/", "%", "<", ">", "(", ")", "[", "]", ",", "=", "."];

fn tokens(text: &str) -> Result<Vec<Token>, EvalError> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut k = 0;
    while k < chars.len() {
        let c = chars[k];
        if c.is_whitespace() {
            k += 1;
        } else if c.is_ascii_digit() || (c == '.' && chars.get(k + 1).is_some_and(char::is_ascii_digit)) {
            let start = k;
            while k < chars.len() && (chars[k].is_ascii_alphanumeric() || chars[k] == '.' || chars[k] == '_' || ((chars[k] == '+' || chars[k] == '-') && matches!(chars[k - 1], 'e' | 'E'))) {
                k += 1;
            }
            let lit: String = chars[start..k].iter().filter(|&&c| c != '_').collect();
            let float = lit.contains(['.', 'e', 'E']) && !lit.starts_with("0x");
            out.push(match (float, lit.parse::<i64>(), lit.parse::<f64>()) {
                (false, Ok(i), _) => Token::Int(i),
                (true, _, Ok(f)) => Token::Float(f),
                _ => return fail(format!("'{lit}' is not a number this evaluator reads (decimal integers within 64 bits and decimal floats)")),
            });
        } else if c == '\'' || c == '"' {
            k += 1;
            let mut s = String::new();
            loop {
                match chars.get(k) {
                    None => return fail(format!("the string opened with {c} is not closed")),
                    Some(&q) if q == c => break,
                    Some('\\') => {
                        k += 1;
                        match chars.get(k) {
                            Some('n') => s.push('\n'),
                            Some('t') => s.push('\t'),
                            Some(&e @ ('\\' | '\'' | '"')) => s.push(e),
                            Some(&e) => {
                                s.push('\\');
                                s.push(e);
                            }
                            None => return fail(format!("the string opened with {c} is not closed")),
                        }
                    }
                    Some(&x) => s.push(x),
                }
                k += 1;
            }
            k += 1;
            out.push(Token::Str(s));
        } else if c.is_alphabetic() || c == '_' {
            let start = k;
            while k < chars.len() && (chars[k].is_alphanumeric() || chars[k] == '_') {
                k += 1;
            }
            out.push(Token::Name(chars[start..k].iter().collect()));
        } else {
            let rest: String = chars[k..chars.len().min(k + 2)].iter().collect();
            match OPS.iter().find(|op| rest.starts_with(**op)) {
                Some(op) => {
                    out.push(Token::Op(op));
                    k += op.chars().count();
                }
                None => return fail(format!("'{c}' is not part of the expressions this evaluator reads")),
            }
        }
    }
    Ok(out)
}

#[derive(Debug)]
enum Expr {
    Lit(Value),
    Seq(Vec<Expr>, bool),
    Not(Box<Expr>),
    Neg(Box<Expr>),
    And(Box<Expr>, Box<Expr>),
    Or(Box<Expr>, Box<Expr>),
    If { then: Box<Expr>, cond: Box<Expr>, other: Box<Expr> },
    /// `a op1 b op2 c ..`, Python's chained comparison.
    Compare(Box<Expr>, Vec<(&'static str, Expr)>),
    Binary(&'static str, Box<Expr>, Box<Expr>),
}

struct Parser {
    toks: Vec<Token>,
    pos: usize,
    /// Open brackets and unary operators around the cursor (bounded: the stack is).
    depth: usize,
}

/// How deep an expression may nest, and how long it may be (the evaluator recurses over it).
const MAX_DEPTH: usize = 100;
const MAX_TOKENS: usize = 1000;
/// The longest text `'..' * n` may make.
const MAX_TEXT: usize = 1 << 20;

impl Parser {
    fn peek(&self) -> Option<&Token> {
        self.toks.get(self.pos)
    }

    fn is_op(&self, op: &str) -> bool {
        matches!(self.peek(), Some(Token::Op(o)) if *o == op)
    }

    fn is_name(&self, n: &str) -> bool {
        matches!(self.peek(), Some(Token::Name(x)) if x == n)
    }

    fn expect_op(&mut self, op: &str) -> Result<(), EvalError> {
        if self.is_op(op) {
            self.pos += 1;
            Ok(())
        } else {
            fail(format!("expected '{op}', found {}", self.describe()))
        }
    }

    fn describe(&self) -> String {
        match self.peek() {
            None => "the end of the expression".into(),
            Some(Token::Op(o)) => format!("'{o}'"),
            Some(Token::Name(n)) => format!("'{n}'"),
            Some(Token::Str(s)) => format!("the string '{s}'"),
            Some(Token::Int(i)) => format!("the number {i}"),
            Some(Token::Float(f)) => format!("the number {f}"),
        }
    }

    fn expr(&mut self) -> Result<Expr, EvalError> {
        let then = self.or_test()?;
        if !self.is_name("if") {
            return Ok(then);
        }
        self.pos += 1;
        let cond = self.or_test()?;
        if !self.is_name("else") {
            return fail(format!("expected 'else' in a conditional expression, found {}", self.describe()));
        }
        self.pos += 1;
        let other = self.expr()?;
        Ok(Expr::If { then: Box::new(then), cond: Box::new(cond), other: Box::new(other) })
    }

    fn or_test(&mut self) -> Result<Expr, EvalError> {
        self.boolean_level("or", Parser::and_test, Expr::Or)
    }

    fn and_test(&mut self) -> Result<Expr, EvalError> {
        self.boolean_level("and", Parser::not_test, Expr::And)
    }

    /// `next (word next)*`, left to right.
    fn boolean_level(&mut self, word: &str, next: fn(&mut Parser) -> Result<Expr, EvalError>, join: fn(Box<Expr>, Box<Expr>) -> Expr) -> Result<Expr, EvalError> {
        let mut e = next(self)?;
        while self.is_name(word) {
            self.pos += 1;
            e = join(Box::new(e), Box::new(next(self)?));
        }
        Ok(e)
    }

    fn not_test(&mut self) -> Result<Expr, EvalError> {
        if self.is_name("not") {
            self.pos += 1;
            return Ok(Expr::Not(Box::new(self.nested(Parser::not_test)?)));
        }
        self.comparison()
    }

    fn comparison(&mut self) -> Result<Expr, EvalError> {
        let first = self.arith()?;
        let mut rest = Vec::new();
        loop {
            let op = match self.peek() {
                Some(Token::Op(o @ ("==" | "!=" | "<" | "<=" | ">" | ">="))) => *o,
                Some(Token::Name(n)) if n == "in" => "in",
                Some(Token::Name(n)) if n == "not" && matches!(self.toks.get(self.pos + 1), Some(Token::Name(m)) if m == "in") => {
                    self.pos += 1;
                    "not in"
                }
                Some(Token::Name(n)) if n == "is" => return fail("'is' is not supported (compare with ==)"),
                _ => break,
            };
            self.pos += 1;
            rest.push((op, self.arith()?));
        }
        Ok(if rest.is_empty() { first } else { Expr::Compare(Box::new(first), rest) })
    }

    fn binary_level(&mut self, ops: &[&'static str], next: fn(&mut Parser) -> Result<Expr, EvalError>) -> Result<Expr, EvalError> {
        let mut e = next(self)?;
        while let Some(op) = ops.iter().find(|o| self.is_op(o)) {
            self.pos += 1;
            e = Expr::Binary(op, Box::new(e), Box::new(next(self)?));
        }
        Ok(e)
    }

    fn arith(&mut self) -> Result<Expr, EvalError> {
        self.binary_level(&["+", "-"], Parser::term)
    }

    fn term(&mut self) -> Result<Expr, EvalError> {
        self.binary_level(&["*", "/", "//", "%"], Parser::factor)
    }

    /// Runs `f` one level deeper, refusing past MAX_DEPTH.
    fn nested(&mut self, f: fn(&mut Parser) -> Result<Expr, EvalError>) -> Result<Expr, EvalError> {
        if self.depth >= MAX_DEPTH {
            return fail(format!("the expression nests deeper than {MAX_DEPTH}"));
        }
        self.depth += 1;
        let e = f(self);
        self.depth -= 1;
        e
    }

    fn factor(&mut self) -> Result<Expr, EvalError> {
        self.nested(Parser::unary)
    }

    fn unary(&mut self) -> Result<Expr, EvalError> {
        if self.is_op("-") {
            self.pos += 1;
            return Ok(Expr::Neg(Box::new(self.factor()?)));
        }
        if self.is_op("+") {
            self.pos += 1;
            return Ok(Expr::Binary("+", Box::new(Expr::Lit(Value::Int(0))), Box::new(self.factor()?)));
        }
        let base = self.atom()?;
        if self.is_op("**") {
            self.pos += 1;
            // Right-associative, and binds tighter than a unary minus on its left only.
            return Ok(Expr::Binary("**", Box::new(base), Box::new(self.factor()?)));
        }
        Ok(base)
    }

    fn items(&mut self, close: &str) -> Result<(Vec<Expr>, bool), EvalError> {
        let mut items = Vec::new();
        let mut comma = false;
        while !self.is_op(close) {
            items.push(self.expr()?);
            if self.is_op(",") {
                self.pos += 1;
                comma = true;
            } else {
                break;
            }
        }
        self.expect_op(close)?;
        Ok((items, comma))
    }

    fn atom(&mut self) -> Result<Expr, EvalError> {
        let Some(tok) = self.peek().cloned() else { return fail("the expression ends where a value was expected") };
        self.pos += 1;
        Ok(match tok {
            Token::Int(i) => Expr::Lit(Value::Int(i)),
            Token::Float(f) => Expr::Lit(Value::Float(f)),
            Token::Str(mut s) => {
                // Adjacent string literals are one string, as in Python.
                while let Some(Token::Str(more)) = self.peek() {
                    s.push_str(more);
                    self.pos += 1;
                }
                Expr::Lit(Value::Str(s))
            }
            Token::Name(n) if n == "True" => Expr::Lit(Value::Bool(true)),
            Token::Name(n) if n == "False" => Expr::Lit(Value::Bool(false)),
            Token::Name(n) => {
                let what = if self.is_op("(") { "function calls" } else if self.is_op(".") { "attributes and modules" } else { "names" };
                return fail(format!("'{n}': {what} are not supported (only literals and operators: write true as True, a text as '...')"));
            }
            Token::Op("(") => {
                let (mut items, comma) = self.items(")")?;
                if items.len() == 1 && !comma {
                    items.pop().expect("one item")
                } else {
                    Expr::Seq(items, true)
                }
            }
            Token::Op("[") => Expr::Seq(self.items("]")?.0, false),
            Token::Op(o) => return fail(format!("'{o}' where a value was expected")),
        })
    }
}

fn truthy(v: &Value) -> bool {
    match v {
        Value::Bool(b) => *b,
        Value::Int(i) => *i != 0,
        Value::Float(f) => *f != 0.0,
        Value::Str(s) => !s.is_empty(),
        Value::Seq(s, _) => !s.is_empty(),
    }
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::Bool(_) => "bool",
        Value::Int(_) => "int",
        Value::Float(_) => "float",
        Value::Str(_) => "str",
        Value::Seq(_, true) => "tuple",
        Value::Seq(_, false) => "list",
    }
}

/// A number as Python sees it in arithmetic (a bool is an int).
enum Num {
    I(i64),
    F(f64),
}

fn num(v: &Value) -> Option<Num> {
    match v {
        Value::Bool(b) => Some(Num::I(i64::from(*b))),
        Value::Int(i) => Some(Num::I(*i)),
        Value::Float(f) => Some(Num::F(*f)),
        _ => None,
    }
}

fn as_f64(n: &Num) -> f64 {
    match n {
        Num::I(i) => *i as f64,
        Num::F(f) => *f,
    }
}

fn overflow<T>(op: &str) -> Result<T, EvalError> {
    fail(format!("integer overflow in '{op}' (this evaluator's integers are 64-bit)"))
}

/// Python's float modulo: the result takes the divisor's sign.
fn py_fmod(a: f64, b: f64) -> f64 {
    let m = a % b;
    if m != 0.0 && (m < 0.0) != (b < 0.0) {
        m + b
    } else {
        m
    }
}

fn arithmetic(op: &str, a: &Value, b: &Value) -> Result<Value, EvalError> {
    let bad = || fail(format!("unsupported operand types for {op}: '{}' and '{}'", type_name(a), type_name(b)));
    match (op, a, b) {
        ("+", Value::Str(x), Value::Str(y)) => return Ok(Value::Str(format!("{x}{y}"))),
        ("+", Value::Seq(x, t), Value::Seq(y, u)) if t == u => return Ok(Value::Seq(x.iter().chain(y).cloned().collect(), *t)),
        _ => {}
    }
    if let ("*", (Value::Str(s), n) | (n, Value::Str(s))) = (op, (a, b)) {
        let Some(Num::I(k)) = num(n) else { return bad() };
        let k = usize::try_from(k).unwrap_or(0);
        if s.len().saturating_mul(k) > MAX_TEXT {
            return fail(format!("'*' would make a text longer than {MAX_TEXT} bytes"));
        }
        return Ok(Value::Str(s.repeat(k)));
    }
    let (Some(x), Some(y)) = (num(a), num(b)) else { return bad() };
    let zero = |what: &str| fail(format!("{what} by zero"));
    Ok(match (x, y) {
        (Num::I(x), Num::I(y)) => match op {
            "+" => Value::Int(x.checked_add(y).map_or_else(|| overflow(op), Ok)?),
            "-" => Value::Int(x.checked_sub(y).map_or_else(|| overflow(op), Ok)?),
            "*" => Value::Int(x.checked_mul(y).map_or_else(|| overflow(op), Ok)?),
            "/" if y == 0 => return zero("division"),
            "/" => Value::Float(x as f64 / y as f64),
            "//" | "%" if y == 0 => return zero("integer division or modulo"),
            "//" => Value::Int({
                let q = x.checked_div(y).map_or_else(|| overflow(op), Ok)?;
                // Python floors the quotient; Rust truncates it.
                if x % y != 0 && (x < 0) != (y < 0) {
                    q - 1
                } else {
                    q
                }
            }),
            "%" => Value::Int({
                let m = x.checked_rem(y).map_or_else(|| overflow(op), Ok)?;
                if m != 0 && (m < 0) != (y < 0) {
                    m + y
                } else {
                    m
                }
            }),
            "**" if y < 0 => {
                if x == 0 {
                    return fail("0.0 cannot be raised to a negative power");
                }
                Value::Float((x as f64).powf(y as f64))
            }
            "**" => Value::Int(u32::try_from(y).ok().and_then(|e| x.checked_pow(e)).map_or_else(|| overflow(op), Ok)?),
            _ => unreachable!("arithmetic operators only"),
        },
        (x, y) => {
            let (x, y) = (as_f64(&x), as_f64(&y));
            match op {
                "+" => Value::Float(x + y),
                "-" => Value::Float(x - y),
                "*" => Value::Float(x * y),
                "/" | "//" | "%" if y == 0.0 => return zero("float division"),
                "/" => Value::Float(x / y),
                "%" => Value::Float(py_fmod(x, y)),
                "//" => Value::Float(((x - py_fmod(x, y)) / y).round()),
                "**" if x == 0.0 && y < 0.0 => return fail("0.0 cannot be raised to a negative power"),
                "**" if x < 0.0 && y.fract() != 0.0 => return fail("a negative number to a fractional power is complex, which this evaluator does not do"),
                "**" => Value::Float(x.powf(y)),
                _ => unreachable!("arithmetic operators only"),
            }
        }
    })
}

fn equal(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Str(x), Value::Str(y)) => x == y,
        (Value::Seq(x, t), Value::Seq(y, u)) => t == u && x.len() == y.len() && x.iter().zip(y).all(|(p, q)| equal(p, q)),
        _ => match (num(a), num(b)) {
            (Some(Num::I(x)), Some(Num::I(y))) => x == y,
            (Some(x), Some(y)) => as_f64(&x) == as_f64(&y),
            _ => false,
        },
    }
}

fn order(op: &str, a: &Value, b: &Value) -> Result<Ordering, EvalError> {
    match (a, b) {
        (Value::Str(x), Value::Str(y)) => Ok(x.cmp(y)),
        _ => match (num(a), num(b)) {
            (Some(Num::I(x)), Some(Num::I(y))) => Ok(x.cmp(&y)),
            // NaN is handled by the caller: every ordering with it is false.
            (Some(x), Some(y)) => Ok(as_f64(&x).partial_cmp(&as_f64(&y)).unwrap_or(Ordering::Equal)),
            _ => fail(format!("'{op}' not supported between instances of '{}' and '{}'", type_name(a), type_name(b))),
        },
    }
}

fn compare(op: &str, a: &Value, b: &Value) -> Result<bool, EvalError> {
    Ok(match op {
        "==" => equal(a, b),
        "!=" => !equal(a, b),
        "in" | "not in" => {
            let found = match b {
                Value::Str(hay) => match a {
                    Value::Str(needle) => hay.contains(needle.as_str()),
                    _ => return fail(format!("'in <string>' requires a string as left operand, not {}", type_name(a))),
                },
                Value::Seq(items, _) => items.iter().any(|x| equal(a, x)),
                _ => return fail(format!("argument of type '{}' is not iterable", type_name(b))),
            };
            found == (op == "in")
        }
        _ => {
            let nan = matches!((num(a), num(b)), (Some(x), Some(y)) if as_f64(&x).is_nan() || as_f64(&y).is_nan());
            let o = order(op, a, b)?;
            !nan && match op {
                "<" => o == Ordering::Less,
                "<=" => o != Ordering::Greater,
                ">" => o == Ordering::Greater,
                _ => o != Ordering::Less,
            }
        }
    })
}

fn run(e: &Expr) -> Result<Value, EvalError> {
    Ok(match e {
        Expr::Lit(v) => v.clone(),
        Expr::Seq(items, tuple) => Value::Seq(items.iter().map(run).collect::<Result<_, _>>()?, *tuple),
        Expr::Not(x) => Value::Bool(!truthy(&run(x)?)),
        Expr::Neg(x) => match run(x)? {
            Value::Float(f) => Value::Float(-f),
            v => match num(&v) {
                Some(Num::I(i)) => Value::Int(i.checked_neg().map_or_else(|| overflow("-"), Ok)?),
                _ => return fail(format!("bad operand type for unary -: '{}'", type_name(&v))),
            },
        },
        Expr::And(a, b) => {
            let a = run(a)?;
            if truthy(&a) {
                run(b)?
            } else {
                a
            }
        }
        Expr::Or(a, b) => {
            let a = run(a)?;
            if truthy(&a) {
                a
            } else {
                run(b)?
            }
        }
        Expr::If { then, cond, other } => {
            if truthy(&run(cond)?) {
                run(then)?
            } else {
                run(other)?
            }
        }
        Expr::Compare(first, rest) => {
            let mut left = run(first)?;
            for (op, right) in rest {
                let right = run(right)?;
                if !compare(op, &left, &right)? {
                    return Ok(Value::Bool(false));
                }
                left = right;
            }
            Value::Bool(true)
        }
        Expr::Binary(op, a, b) => arithmetic(op, &run(a)?, &run(b)?)?,
    })
}

/// Python's `repr` of a float (shortest round trip; exponent form below 1e-4 and from 1e16).
fn float_repr(f: f64) -> String {
    if f.is_nan() {
        return "nan".into();
    }
    if f.is_infinite() {
        return if f > 0.0 { "inf".into() } else { "-inf".into() };
    }
    let sign = if f.is_sign_negative() { "-" } else { "" };
    let sci = format!("{:e}", f.abs());
    let (mantissa, exp) = sci.split_once('e').expect("LowerExp has an exponent");
    let exp: i32 = exp.parse().expect("LowerExp's exponent is an integer");
    let digits: String = mantissa.chars().filter(|c| *c != '.').collect();
    if (-4..16).contains(&exp) {
        if exp < 0 {
            return format!("{sign}0.{}{digits}", "0".repeat((-exp - 1) as usize));
        }
        let point = exp as usize + 1;
        if digits.len() > point {
            format!("{sign}{}.{}", &digits[..point], &digits[point..])
        } else {
            format!("{sign}{digits}{}.0", "0".repeat(point - digits.len()))
        }
    } else {
        let m = if digits.len() > 1 { format!("{}.{}", &digits[..1], &digits[1..]) } else { digits };
        format!("{sign}{m}e{}{:02}", if exp < 0 { '-' } else { '+' }, exp.abs())
    }
}

fn repr(v: &Value) -> String {
    match v {
        Value::Str(s) => format!("'{}'", s.replace('\\', "\\\\").replace('\'', "\\'")),
        other => str_of(other),
    }
}

/// Python's `str()` of a value.
fn str_of(v: &Value) -> String {
    match v {
        Value::Bool(true) => "True".into(),
        Value::Bool(false) => "False".into(),
        Value::Int(i) => i.to_string(),
        Value::Float(f) => float_repr(*f),
        Value::Str(s) => s.clone(),
        Value::Seq(items, tuple) => {
            let inner: Vec<String> = items.iter().map(repr).collect();
            match (tuple, items.len()) {
                (true, 1) => format!("({},)", inner[0]),
                (true, _) => format!("({})", inner.join(", ")),
                (false, _) => format!("[{}]", inner.join(", ")),
            }
        }
    }
}

/// `str(eval(text))` for the supported subset of Python.
pub fn evaluate(text: &str) -> Result<String, EvalError> {
    let toks = tokens(text)?;
    if toks.len() > MAX_TOKENS {
        return fail(format!("the expression is longer than {MAX_TOKENS} tokens"));
    }
    let mut p = Parser { toks, pos: 0, depth: 0 };
    let e = p.expr()?;
    if p.pos < p.toks.len() {
        return fail(format!("unexpected {} after a complete expression", p.describe()));
    }
    Ok(str_of(&run(&e)?))
}

#[cfg(test)]
mod tests {
    use super::evaluate;

    /// Each expected value is what Python 3 prints for `str(eval(expr))`.
    #[test]
    fn gives_python_results() {
        let cases = [
            // launch's test_eval_subst (test/launch/frontend/test_substitutions.py)
            ("'asd' + 'bsd'", "asdbsd"),
            // The "Using Substitutions" tutorial's condition, with its arguments substituted.
            ("200 == 200 and True", "True"),
            ("'turtlesim1' == 'turtlesim2'", "False"),
            ("1 + 2 * 3", "7"),
            ("(1 + 2) * 3", "9"),
            ("7 / 2", "3.5"),
            ("4 / 2", "2.0"),
            ("-7 // 2", "-4"),
            ("7 // -2", "-4"),
            ("-7 % 3", "2"),
            ("7.5 // 2", "3.0"),
            ("-7.5 % 2", "0.5"),
            ("2 ** 10", "1024"),
            ("2 ** -1", "0.5"),
            ("-2 ** 2", "-4"),
            ("2 ** 3 ** 2", "512"),
            ("0.1 + 0.2", "0.30000000000000004"),
            ("1e16", "1e+16"),
            ("1e15", "1000000000000000.0"),
            ("0.0001", "0.0001"),
            ("0.00001", "1e-05"),
            ("1.5e-7", "1.5e-07"),
            ("-0.0", "-0.0"),
            ("True + True", "2"),
            ("1 < 2 < 3", "True"),
            ("3 > 2 > 2", "False"),
            ("1 == 1.0", "True"),
            ("'1' == 1", "False"),
            ("'a' < 'b'", "True"),
            ("'ns' in 'my_ns'", "True"),
            ("'x' not in ['a', 'b']", "True"),
            ("2 in (1, 2)", "True"),
            ("not ''", "True"),
            ("0 or 'fallback'", "fallback"),
            ("'' and 1", ""),
            ("'a' if 1 > 2 else 'b'", "b"),
            ("'sim' if 'True' == 'True' else 'real'", "sim"),
            ("'ab' * 3", "ababab"),
            ("[1, 'a']", "[1, 'a']"),
            ("(1,)", "(1,)"),
            ("'it' 's'", "its"),
            ("\"don't\"", "don't"),
            ("1 if True else 1 / 0", "1"),
            ("False and 1 / 0", "False"),
        ];
        for (expr, want) in cases {
            assert_eq!(evaluate(expr).unwrap_or_else(|e| panic!("{expr}: {e}")), want, "{expr}");
        }
    }

    #[test]
    fn refuses_what_it_does_not_evaluate() {
        let cases: [(&str, &str); 24] = [
            ("__import__('os').system('true')", "function calls are not supported"),
            ("ceil(1.3)", "function calls are not supported"),
            ("math.pi", "attributes and modules are not supported"),
            ("x + 1", "'x': names are not supported"),
            ("1 / 0", "division by zero"),
            ("1 % 0", "by zero"),
            ("'a' + 1", "unsupported operand types for +: 'str' and 'int'"),
            ("'a' < 1", "'<' not supported between instances of 'str' and 'int'"),
            ("1 in 2", "argument of type 'int' is not iterable"),
            ("9223372036854775807 + 1", "integer overflow"),
            ("1 +", "the expression ends where a value was expected"),
            ("(1", "expected ')'"),
            ("1 2", "unexpected the number 2"),
            ("'open", "not closed"),
            ("1 if 2", "expected 'else'"),
            ("a = 1", "names are not supported"),
            ("1 = 1", "unexpected '='"),
            ("x is None", "names are not supported"),
            ("1 @ 2", "'@' is not part of"),
            ("'ab' * 1000000000", "longer than 1048576 bytes"),
            ("'ab' * 1.5", "unsupported operand types for *: 'str' and 'float'"),
            (&"(".repeat(200), "nests deeper than 100"),
            (&"not ".repeat(200), "nests deeper than 100"),
            (&"1 + ".repeat(100_000), "longer than 1000 tokens"),
        ];
        for (expr, want) in cases {
            let e = evaluate(expr).expect_err(expr).to_string();
            assert!(e.contains(want), "{expr}: {e}");
        }
    }
}
