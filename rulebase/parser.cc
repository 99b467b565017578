// Lexer and recursive-descent parser for the rule language (rules.md section 2).
#include <algorithm>
#include <cctype>
#include <cstdio>
#include <stdexcept>

#include "rulebase/syntax.h"

namespace rbs::rulebase {

std::string Diagnostic::ToString() const {
  return file + ":" + std::to_string(loc.line) + ":" + std::to_string(loc.col) +
         ": error: " + message;
}

bool IsKeyword(const std::string& w) {
  static const char* const kWords[] = {"const", "def",    "rule", "forbid", "when", "class",
                                       "exists", "forall", "in",   "and",    "or",   "not",
                                       "true",  "false"};
  for (const char* k : kWords) {
    if (w == k) return true;
  }
  return false;
}

namespace {

enum class Tok { kName, kNumber, kString, kPunct, kEnd, kBad };

struct Token {
  Tok kind = Tok::kEnd;
  std::string text;
  SourceLoc loc;
};

std::string Describe(const Token& t) {
  switch (t.kind) {
    case Tok::kEnd: return "end of file";
    case Tok::kString: return "a string";
    case Tok::kNumber: return "number '" + t.text + "'";
    case Tok::kName:
      if (IsKeyword(t.text)) return "keyword '" + t.text + "'";
      return "'" + t.text + "'";
    default: return "'" + t.text + "'";
  }
}

// A longer number literal is refused (the exponent is bounded by 400 as well).
constexpr std::size_t kMaxNumberChars = 400;

class Lexer {
 public:
  explicit Lexer(const std::string& text) : s_(text) {}

  // Tokenizes everything; a bad character becomes a kBad token carrying the message.
  std::vector<Token> Run() {
    std::vector<Token> out;
    for (;;) {
      SkipSpace();
      Token t;
      t.loc = {line_, col_};
      if (i_ >= s_.size()) {
        out.push_back(t);
        return out;
      }
      const char c = s_[i_];
      if (std::isalpha(static_cast<unsigned char>(c)) || c == '_') {
        t.kind = Tok::kName;
        while (i_ < s_.size() && (std::isalnum(static_cast<unsigned char>(s_[i_])) ||
                                  s_[i_] == '_')) {
          t.text.push_back(Next());
        }
      } else if (std::isdigit(static_cast<unsigned char>(c))) {
        LexNumber(&t);
      } else if (c == '"') {
        LexString(&t);
      } else {
        LexPunct(&t);
      }
      out.push_back(t);
      if (t.kind == Tok::kBad) {
        out.push_back(Token{Tok::kEnd, "", {line_, col_}});
        return out;
      }
    }
  }

 private:
  char Next() {
    const char c = s_[i_++];
    if (c == '\n') {
      ++line_;
      col_ = 1;
    } else {
      ++col_;
    }
    return c;
  }
  bool Digit(std::size_t k) const {
    return k < s_.size() && std::isdigit(static_cast<unsigned char>(s_[k]));
  }

  void SkipSpace() {
    while (i_ < s_.size()) {
      const char c = s_[i_];
      if (c == '#') {
        while (i_ < s_.size() && s_[i_] != '\n') Next();
      } else if (c == ' ' || c == '\t' || c == '\n' || c == '\r') {
        Next();
      } else {
        return;
      }
    }
  }

  void LexNumber(Token* t) {
    t->kind = Tok::kNumber;
    while (Digit(i_)) t->text.push_back(Next());
    if (i_ < s_.size() && s_[i_] == '.' && Digit(i_ + 1)) {
      t->text.push_back(Next());
      while (Digit(i_)) t->text.push_back(Next());
    }
    if (i_ < s_.size() && (s_[i_] == 'e' || s_[i_] == 'E')) {
      std::size_t k = i_ + 1;
      if (k < s_.size() && (s_[k] == '+' || s_[k] == '-')) ++k;
      if (Digit(k)) {
        while (i_ < k) t->text.push_back(Next());
        while (Digit(i_)) t->text.push_back(Next());
      }
    }
    if (i_ < s_.size() && (std::isalpha(static_cast<unsigned char>(s_[i_])) || s_[i_] == '_')) {
      t->kind = Tok::kBad;
      t->text = "malformed number '" + t->text + s_[i_] +
                "...': a number is digits with an optional fraction and exponent (5, 0.5, 1e-3)";
    } else if (t->text.size() > kMaxNumberChars) {
      // Its exact rational would take time quadratic in its length to build and reduce.
      t->kind = Tok::kBad;
      t->text = "number '" + t->text.substr(0, 10) + "...' has " +
                std::to_string(t->text.size()) + " characters, more than " +
                std::to_string(kMaxNumberChars);
    }
  }

  void LexString(Token* t) {
    t->kind = Tok::kString;
    Next();
    while (i_ < s_.size() && s_[i_] != '"' && s_[i_] != '\n') {
      char c = Next();
      if (c == '\\' && i_ < s_.size() && (s_[i_] == '"' || s_[i_] == '\\')) c = Next();
      t->text.push_back(c);
    }
    if (i_ >= s_.size() || s_[i_] != '"') {
      t->kind = Tok::kBad;
      t->text = "unterminated string (a doc string ends with '\"' on the same line)";
      return;
    }
    Next();
  }

  void LexPunct(Token* t) {
    t->kind = Tok::kPunct;
    const char c = s_[i_];
    const char d = i_ + 1 < s_.size() ? s_[i_ + 1] : '\0';
    if ((c == '<' || c == '>' || c == '=' || c == '!') && d == '=') {
      t->text = {Next(), Next()};
      return;
    }
    static const std::string kSingle = ":,().+-*/^<>=";
    if (kSingle.find(c) != std::string::npos) {
      t->text = std::string(1, Next());
      return;
    }
    t->kind = Tok::kBad;
    const auto u = static_cast<unsigned char>(c);
    if (u >= 0x21 && u < 0x7f) {
      t->text = std::string("unexpected character '") + c + "'";
    } else {  // not printable: name the byte instead of echoing it
      char hex[8];
      std::snprintf(hex, sizeof hex, "0x%02x", u);
      t->text = std::string("unexpected byte ") + hex +
                (u == 0 ? " (NUL)" : u >= 0x80 ? " (not ASCII; names and operators are ASCII)"
                                               : " (a control character)");
    }
    Next();
  }

  const std::string& s_;
  std::size_t i_ = 0;
  int line_ = 1, col_ = 1;
};

struct SyntaxError {
  SourceLoc loc;
  std::string message;
};

std::string TooDeep() {
  return "the expression nests more than " + std::to_string(kMaxExprDepth) +
         " levels deep (parentheses, operators, 'not', quantifiers); simplify it or split the "
         "rule";
}

class Parser {
 public:
  Parser(std::vector<Token> toks, SynFile* file, std::vector<Diagnostic>* diags)
      : t_(std::move(toks)), file_(file), diags_(diags) {}

  void Run() {
    while (Peek().kind != Tok::kEnd) {
      try {
        Declaration();
      } catch (const SyntaxError& e) {
        diags_->push_back({file_->file_name, e.loc, e.message});
        Recover();
      }
    }
  }

 private:
  const Token& Peek(int k = 0) const {
    const std::size_t j = std::min(p_ + static_cast<std::size_t>(k), t_.size() - 1);
    return t_[j];
  }
  Token Take() {
    Token t = Peek();
    if (t.kind == Tok::kBad) throw SyntaxError{t.loc, t.text};
    if (p_ < t_.size() - 1) ++p_;
    return t;
  }
  bool IsWord(const char* w, int k = 0) const {
    return Peek(k).kind == Tok::kName && Peek(k).text == w;
  }
  bool IsPunct(const char* p) const { return Peek().kind == Tok::kPunct && Peek().text == p; }
  [[noreturn]] void Expected(const std::string& what) const {
    const Token& t = Peek();
    if (t.kind == Tok::kBad) throw SyntaxError{t.loc, t.text};
    throw SyntaxError{t.loc, "expected " + what + ", got " + Describe(t)};
  }
  void ExpectPunct(const char* p, const std::string& context) {
    if (!IsPunct(p)) Expected(std::string("'") + p + "' " + context);
    Take();
  }
  Token ExpectName(const std::string& what) {
    if (Peek().kind != Tok::kName) Expected(what);
    if (IsKeyword(Peek().text)) {
      throw SyntaxError{Peek().loc, "expected " + what + ", got keyword '" + Peek().text + "'"};
    }
    return Take();
  }
  // Skip to the next token that starts a declaration.
  void Recover() {
    if (Peek().kind == Tok::kBad) {
      p_ = t_.size() - 1;
      return;
    }
    if (p_ < t_.size() - 1) ++p_;
    while (Peek().kind != Tok::kEnd && !IsWord("const") && !IsWord("def") && !IsWord("rule")) {
      if (Peek().kind == Tok::kBad) {
        p_ = t_.size() - 1;
        return;
      }
      ++p_;
    }
  }

  void Declaration() {
    if (IsWord("const")) {
      SynConst c;
      c.loc = Take().loc;
      c.name = ExpectName("a constant name after 'const'").text;
      ExpectPunct("=", "after the constant name");
      c.value = Expr();
      file_->order.emplace_back(0, static_cast<int>(file_->consts.size()));
      file_->consts.push_back(std::move(c));
    } else if (IsWord("def")) {
      SynDef d;
      d.loc = Take().loc;
      d.name = ExpectName("a definition name after 'def'").text;
      if (IsPunct("(")) {
        Take();
        d.params.push_back(ExpectName("a parameter name").text);
        while (IsPunct(",")) {
          Take();
          d.params.push_back(ExpectName("a parameter name").text);
        }
        ExpectPunct(")", "after the parameters");
      }
      ExpectPunct("=", "after the definition head");
      d.body = Expr();
      file_->order.emplace_back(1, static_cast<int>(file_->defs.size()));
      file_->defs.push_back(std::move(d));
    } else if (IsWord("rule")) {
      RuleDecl();
    } else {
      Expected("'const', 'def' or 'rule'");
    }
  }

  void RuleDecl() {
    SynRule r;
    r.loc = Take().loc;
    r.name = ExpectName("a rule name after 'rule'").text;
    while (IsPunct(".")) {
      Take();
      r.name.append(".").append(ExpectName("a name part after '.' in the rule name").text);
    }
    if (Peek().kind == Tok::kString) r.doc = Take().text;
    ExpectPunct(":", "after the rule name and doc string");
    if (!IsWord("forbid")) Expected("'forbid' to start the rule body");
    Take();
    do {
      if (!r.actions.empty()) Take();  // the ','
      const Token a = Peek();
      if (a.kind != Tok::kName || IsKeyword(a.text)) Expected("an action name after 'forbid'");
      r.actions.push_back({a.text, a.loc});
      Take();
    } while (IsPunct(","));
    if (!IsWord("when")) Expected("'when' after the forbidden actions");
    Take();
    r.when = Expr();
    if (IsWord("class")) {
      Take();
      r.class_loc = Peek().loc;
      r.mistake_class = ExpectName("a mistake class name after 'class'").text;
    }
    if (IsWord("severity")) {
      Take();
      r.severity_loc = Peek().loc;
      const Token n = Peek();
      const bool digit = n.kind == Tok::kNumber && n.text.size() == 1 && n.text[0] >= '0' &&
                         n.text[0] <= static_cast<char>('0' + kMaxSeverity);
      if (!digit) {
        Expected("a severity from 0 to " + std::to_string(kMaxSeverity) + " after 'severity'");
      }
      r.severity = n.text[0] - '0';
      Take();
    }
    if (Peek().kind != Tok::kEnd && !IsWord("const") && !IsWord("def") && !IsWord("rule")) {
      Expected("'class', 'severity', 'rule', 'def', 'const' or the end of the file after the "
               "condition");
    }
    file_->order.emplace_back(2, static_cast<int>(file_->rules.size()));
    file_->rules.push_back(std::move(r));
  }

  SynPtr Node(SynKind kind, SourceLoc loc, std::string text = "") {
    auto n = std::make_shared<SynExpr>();
    n->kind = kind;
    n->loc = loc;
    n->text = std::move(text);
    return n;
  }
  // Sets n's depth from its arguments; a tree deeper than kMaxExprDepth is an error at `at`
  // (left-leaning chains such as `a + b + c + ...` grow without recursion in the parser).
  SynPtr Done(SynPtr n, SourceLoc at) {
    for (const SynPtr& a : n->args) n->depth = std::max(n->depth, a->depth + 1);
    if (n->depth > kMaxExprDepth) throw SyntaxError{at, TooDeep()};
    return n;
  }
  // Bounds the parser's own recursion: one level per '(' (which creates no node), `not`, `-`,
  // quantifier and call, reported at the token that opens the level too many.
  class Nest {
   public:
    explicit Nest(Parser* p) : p_(p) {
      if (++p_->nesting_ > kMaxExprDepth) {
        --p_->nesting_;
        throw SyntaxError{p_->Peek().loc, TooDeep()};
      }
    }
    ~Nest() { --p_->nesting_; }
    Nest(const Nest&) = delete;
    Nest& operator=(const Nest&) = delete;

   private:
    Parser* p_;
  };

  SynPtr Expr() {
    SynPtr first = And();
    if (!IsWord("or")) return first;
    SynPtr n = Node(SynKind::kOr, first->loc, "or");
    n->args.push_back(first);
    while (IsWord("or")) {
      Take();
      n->args.push_back(And());
    }
    return Done(n, n->loc);
  }
  SynPtr And() {
    SynPtr first = Not();
    if (!IsWord("and")) return first;
    SynPtr n = Node(SynKind::kAnd, first->loc, "and");
    n->args.push_back(first);
    while (IsWord("and")) {
      Take();
      n->args.push_back(Not());
    }
    return Done(n, n->loc);
  }
  SynPtr Not() {
    if (IsWord("not")) {
      const Nest nest(this);
      SynPtr n = Node(SynKind::kNot, Take().loc, "not");
      n->args.push_back(Not());
      return Done(n, n->loc);
    }
    if (IsWord("exists") || IsWord("forall")) {
      const Nest nest(this);
      const Token q = Take();
      SynPtr n = Node(SynKind::kQuant, q.loc, q.text);
      n->var = ExpectName("a variable name after '" + q.text + "'").text;
      if (!IsWord("in")) Expected("'in' after the quantified variable");
      Take();
      n->group_loc = Peek().loc;
      n->group = ExpectName("a group name after 'in'").text;
      ExpectPunct(":", "after the quantifier's group");
      n->args.push_back(Expr());
      return Done(n, n->loc);
    }
    return Cmp();
  }
  SynPtr Cmp() {
    SynPtr left = Sum();
    static const char* const kOps[] = {"<", "<=", ">", ">=", "==", "!="};
    for (const char* op : kOps) {
      if (!IsPunct(op)) continue;
      const Token t = Take();
      SynPtr n = Node(SynKind::kBinary, left->loc, op);
      n->args = {left, Sum()};
      for (const char* op2 : kOps) {
        if (IsPunct(op2)) {
          throw SyntaxError{Peek().loc, "comparisons do not chain: write 'a < b and b < c'"};
        }
      }
      return Done(n, t.loc);
    }
    if (IsPunct("=")) throw SyntaxError{Peek().loc, "'=' is not a comparison: use '=='"};
    return left;
  }
  SynPtr Sum() {
    SynPtr left = Term();
    while (IsPunct("+") || IsPunct("-")) {
      const Token t = Take();
      SynPtr n = Node(SynKind::kBinary, left->loc, t.text);
      n->args = {left, Term()};
      left = Done(n, t.loc);
    }
    return left;
  }
  SynPtr Term() {
    SynPtr left = Unary();
    while (IsPunct("*") || IsPunct("/")) {
      const Token t = Take();
      SynPtr n = Node(SynKind::kBinary, left->loc, t.text);
      n->args = {left, Unary()};
      left = Done(n, t.loc);
    }
    return left;
  }
  SynPtr Unary() {
    if (IsPunct("-")) {
      const Nest nest(this);
      SynPtr n = Node(SynKind::kNeg, Take().loc, "-");
      n->args.push_back(Unary());
      return Done(n, n->loc);
    }
    SynPtr base = Atom();
    if (!IsPunct("^")) return base;
    const Token caret = Take();
    if (Peek().kind != Tok::kNumber ||
        Peek().text.find_first_not_of("0123456789") != std::string::npos) {
      Expected("a non-negative integer exponent after '^'");
    }
    const Token e = Take();
    if (e.text.size() > 3 || std::stoi(e.text) > 64) {
      throw SyntaxError{e.loc, "exponent " + e.text + " is too large (at most 64)"};
    }
    SynPtr n = Node(SynKind::kPow, base->loc, "^");
    n->exponent = std::stoi(e.text);
    n->args.push_back(base);
    return Done(n, caret.loc);
  }
  SynPtr Atom() {
    const Token& t = Peek();
    if (t.kind == Tok::kNumber) return Node(SynKind::kNumber, t.loc, Take().text);
    if (IsPunct("(")) {
      const Nest nest(this);
      Take();
      SynPtr inner = Expr();
      ExpectPunct(")", "to close '('");
      return inner;
    }
    if (t.kind != Tok::kName) Expected("a number, a name or '('");
    if (t.text == "true" || t.text == "false") return Node(SynKind::kBool, t.loc, Take().text);
    const Token name = ExpectName("a number, a name or '('");
    if (IsPunct(".")) {
      Take();
      SynPtr n = Node(SynKind::kField, name.loc, name.text);
      n->field_loc = Peek().loc;
      n->field = ExpectName("a feature name after '" + name.text + ".'").text;
      return n;
    }
    if (IsPunct("(")) {
      const Nest nest(this);
      Take();
      SynPtr n = Node(SynKind::kCall, name.loc, name.text);
      if (!IsPunct(")")) {
        n->args.push_back(Expr());
        while (IsPunct(",")) {
          Take();
          n->args.push_back(Expr());
        }
      }
      ExpectPunct(")", "to close the call of '" + name.text + "'");
      return Done(n, n->loc);
    }
    return Node(SynKind::kName, name.loc, name.text);
  }

  std::vector<Token> t_;
  std::size_t p_ = 0;
  int nesting_ = 0;  // active Nest guards
  SynFile* file_;
  std::vector<Diagnostic>* diags_;
};

}  // namespace

SynFile ParseSyntax(const std::string& text, const std::string& file_name,
                    std::vector<Diagnostic>* diagnostics) {
  SynFile file;
  file.file_name = file_name;
  Parser(Lexer(text).Run(), &file, diagnostics).Run();
  return file;
}

}  // namespace rbs::rulebase
