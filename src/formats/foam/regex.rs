//! A small regular-expression matcher for OpenFOAM's quoted keywords
//! (`".*"`, `"(U|k|epsilon)Final"`, `"wall[0-9]+"`): the POSIX extended
//! subset of literals, `.`, `[...]` classes (ranges, `^` negation),
//! `*` `+` `?` `{m,n}`, `|`, groups and `\` escapes. Matches are whole-string
//! (as OpenFOAM's keyword matching). Runs as a Pike VM: linear time, no
//! backtracking blow-up.

#[derive(Debug, Clone)]
enum Node {
    Char(char),
    Any,
    Class(Vec<(char, char)>, bool),
    Concat(Vec<Node>),
    Alt(Vec<Node>),
    Repeat(Box<Node>, u32, Option<u32>),
}

#[derive(Debug, Clone)]
enum Inst {
    Char(char),
    Any,
    Class(Vec<(char, char)>, bool),
    Split(usize, usize),
    Jmp(usize),
    Match,
}

/// A compiled pattern.
#[derive(Debug, Clone)]
pub struct Regex {
    prog: Vec<Inst>,
}

const MAX_REPEAT: u32 = 100;
const MAX_PROG: usize = 10_000;

struct P<'a> {
    s: &'a [char],
    i: usize,
    depth: usize,
}

impl P<'_> {
    fn peek(&self) -> Option<char> {
        self.s.get(self.i).copied()
    }
    fn alt(&mut self) -> Option<Node> {
        self.depth += 1;
        if self.depth > 100 {
            return None;
        }
        let mut alts = vec![self.concat()?];
        while self.peek() == Some('|') {
            self.i += 1;
            alts.push(self.concat()?);
        }
        self.depth -= 1;
        Some(if alts.len() == 1 { alts.remove(0) } else { Node::Alt(alts) })
    }
    fn concat(&mut self) -> Option<Node> {
        let mut items = Vec::new();
        while let Some(c) = self.peek() {
            if c == '|' || c == ')' {
                break;
            }
            let atom = self.atom()?;
            items.push(self.repeat(atom)?);
        }
        Some(Node::Concat(items))
    }
    fn repeat(&mut self, mut atom: Node) -> Option<Node> {
        loop {
            let (lo, hi) = match self.peek() {
                Some('*') => (0, None),
                Some('+') => (1, None),
                Some('?') => (0, Some(1)),
                Some('{') => {
                    let close = self.s[self.i..].iter().position(|&c| c == '}')? + self.i;
                    let body: String = self.s[self.i + 1..close].iter().collect();
                    let (a, b) = match body.split_once(',') {
                        Some((a, "")) => (a.trim().parse().ok()?, None),
                        Some((a, b)) => (a.trim().parse().ok()?, Some(b.trim().parse().ok()?)),
                        None => {
                            let n = body.trim().parse().ok()?;
                            (n, Some(n))
                        }
                    };
                    if a > MAX_REPEAT || b.is_some_and(|b| b > MAX_REPEAT || b < a) {
                        return None;
                    }
                    self.i = close;
                    (a, b)
                }
                _ => return Some(atom),
            };
            self.i += 1;
            atom = Node::Repeat(Box::new(atom), lo, hi);
        }
    }
    fn atom(&mut self) -> Option<Node> {
        let c = self.peek()?;
        self.i += 1;
        Some(match c {
            '.' => Node::Any,
            '(' => {
                let inner = self.alt()?;
                if self.peek() != Some(')') {
                    return None;
                }
                self.i += 1;
                inner
            }
            '[' => self.class()?,
            '\\' => {
                let e = self.peek()?;
                self.i += 1;
                match e {
                    'd' => Node::Class(vec![('0', '9')], false),
                    'w' => Node::Class(vec![('a', 'z'), ('A', 'Z'), ('0', '9'), ('_', '_')], false),
                    's' => Node::Class(vec![(' ', ' '), ('\t', '\r')], false),
                    other => Node::Char(other),
                }
            }
            '^' | '$' => Node::Concat(Vec::new()),
            '*' | '+' | '?' => return None,
            other => Node::Char(other),
        })
    }
    fn class(&mut self) -> Option<Node> {
        let neg = self.peek() == Some('^');
        if neg {
            self.i += 1;
        }
        let mut ranges = Vec::new();
        let mut first = true;
        loop {
            let c = self.peek()?;
            self.i += 1;
            if c == ']' && !first {
                break;
            }
            first = false;
            if self.peek() == Some('-') && self.s.get(self.i + 1).is_some_and(|&d| d != ']') {
                let hi = self.s[self.i + 1];
                self.i += 2;
                ranges.push((c, hi));
            } else {
                ranges.push((c, c));
            }
        }
        Some(Node::Class(ranges, neg))
    }
}

fn emit(n: &Node, prog: &mut Vec<Inst>) -> Option<()> {
    if prog.len() > MAX_PROG {
        return None;
    }
    match n {
        Node::Char(c) => prog.push(Inst::Char(*c)),
        Node::Any => prog.push(Inst::Any),
        Node::Class(r, neg) => prog.push(Inst::Class(r.clone(), *neg)),
        Node::Concat(items) => {
            for i in items {
                emit(i, prog)?;
            }
        }
        Node::Alt(alts) => {
            let mut jumps = Vec::new();
            for (k, a) in alts.iter().enumerate() {
                if k + 1 < alts.len() {
                    let split = prog.len();
                    prog.push(Inst::Split(split + 1, 0));
                    emit(a, prog)?;
                    jumps.push(prog.len());
                    prog.push(Inst::Jmp(0));
                    let next = prog.len();
                    prog[split] = Inst::Split(split + 1, next);
                } else {
                    emit(a, prog)?;
                }
            }
            let end = prog.len();
            for j in jumps {
                prog[j] = Inst::Jmp(end);
            }
        }
        Node::Repeat(inner, lo, hi) => {
            for _ in 0..*lo {
                emit(inner, prog)?;
            }
            match hi {
                None => {
                    let split = prog.len();
                    prog.push(Inst::Split(split + 1, 0));
                    emit(inner, prog)?;
                    prog.push(Inst::Jmp(split));
                    let end = prog.len();
                    prog[split] = Inst::Split(split + 1, end);
                }
                Some(hi) => {
                    let mut splits = Vec::new();
                    for _ in *lo..*hi {
                        splits.push(prog.len());
                        prog.push(Inst::Split(prog.len() + 1, 0));
                        emit(inner, prog)?;
                    }
                    let end = prog.len();
                    for s in splits {
                        prog[s] = Inst::Split(s + 1, end);
                    }
                }
            }
        }
    }
    Some(())
}

impl Regex {
    /// Compile `pattern`; `None` if it is not a pattern this matcher reads.
    pub fn new(pattern: &str) -> Option<Regex> {
        let chars: Vec<char> = pattern.chars().collect();
        let mut p = P { s: &chars, i: 0, depth: 0 };
        let node = p.alt()?;
        if p.i != chars.len() {
            return None;
        }
        let mut prog = Vec::new();
        emit(&node, &mut prog)?;
        prog.push(Inst::Match);
        Some(Regex { prog })
    }

    /// Whether the whole of `text` matches.
    pub fn is_match(&self, text: &str) -> bool {
        let n = self.prog.len();
        let mut cur: Vec<usize> = Vec::new();
        let mut seen = vec![usize::MAX; n];
        self.add(&mut cur, &mut seen, 0, 0);
        for (step, c) in text.chars().enumerate() {
            let mut next = Vec::new();
            for &pc in &cur {
                let ok = match &self.prog[pc] {
                    Inst::Char(x) => *x == c,
                    Inst::Any => true,
                    Inst::Class(r, neg) => r.iter().any(|&(a, b)| a <= c && c <= b) != *neg,
                    _ => false,
                };
                if ok {
                    self.add(&mut next, &mut seen, pc + 1, step + 1);
                }
            }
            cur = next;
            if cur.is_empty() {
                return false;
            }
        }
        cur.iter().any(|&pc| matches!(self.prog[pc], Inst::Match))
    }

    fn add(&self, list: &mut Vec<usize>, seen: &mut [usize], pc: usize, step: usize) {
        let mut stack = vec![pc];
        while let Some(pc) = stack.pop() {
            if pc >= self.prog.len() || seen[pc] == step {
                continue;
            }
            seen[pc] = step;
            match self.prog[pc] {
                Inst::Split(a, b) => {
                    stack.push(b);
                    stack.push(a);
                }
                Inst::Jmp(a) => stack.push(a),
                _ => list.push(pc),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Regex;

    fn m(p: &str, t: &str) -> bool {
        Regex::new(p).is_some_and(|r| r.is_match(t))
    }

    #[test]
    fn common_openfoam_patterns() {
        assert!(m(".*", "anything"));
        assert!(m(".*", ""));
        assert!(m("(U|k|epsilon)Final", "kFinal"));
        assert!(!m("(U|k|epsilon)Final", "pFinal"));
        assert!(m("wall[0-9]+", "wall12"));
        assert!(!m("wall[0-9]+", "wall"));
        assert!(m("div\\(phi,U\\)", "div(phi,U)"));
        assert!(m("p_rgh.*", "p_rghFinal"));
        assert!(m("[^a]b?c{2,3}", "xcc"));
        assert!(!m("[^a]b?c{2,3}", "acc"));
        assert!(!m("abc", "abcd"));
        assert!(Regex::new("(ab").is_none());
        assert!(Regex::new("*a").is_none());
    }
}
