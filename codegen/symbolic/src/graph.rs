//! The hash-consed expression graph: every structurally distinct expression is stored once, in a
//! per-thread arena, and referred to by a small copyable handle.
//!
//! Why a thread-local arena rather than an explicit context object: it lets expressions be written
//! with ordinary operators (`m * g * (h - l)`), which keeps the mechanics code and the model-building
//! API close to the paper's notation. The price is that handles must not leave their thread, which
//! the `!Send` marker on [`Expr`] enforces at compile time.

use std::cell::RefCell;
use std::hash::BuildHasher;
use std::marker::PhantomData;
use std::rc::Rc;

use hashbrown::HashTable;
use hashbrown::hash_table::Entry;
use rustc_hash::{FxBuildHasher, FxHashMap};

use crate::rational::Rational;

/// A handle to an expression node in the current thread's arena.
///
/// Two handles are equal exactly when the expressions are structurally equal after canonical
/// simplification, because constructors only ever intern canonical nodes.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Expr {
    id: u32,
    _not_send: PhantomData<*const ()>,
}

/// A handle to a symbol: a parameter, time, a coordinate or one of its derivatives, an input, a
/// disturbance channel, or a free variable such as the integration variable of a body.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub struct Symbol {
    id: u32,
    _not_send: PhantomData<*const ()>,
}

/// What a symbol stands for; decides how it behaves under the total time derivative.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub enum SymbolKind {
    /// A constant of the model (mass, length, ...): its time derivative is zero.
    Parameter,
    /// Time itself.
    Time,
    /// A generalized coordinate (`order` 0), its velocity (1) or its acceleration (2).
    Coordinate {
        /// 0 for q, 1 for q', 2 for q''.
        order: u8,
    },
    /// A control input (a generalized force such as `F_x`).
    Input,
    /// A disturbance channel (`v_f` of eq. (19)).
    Disturbance,
    /// Any other variable, constant in time: the arc parameter `s` of a line body, for example.
    Free,
}

/// The function heads the engine knows.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub enum Func {
    /// Sine.
    Sin,
    /// Cosine.
    Cos,
    /// Tangent.
    Tan,
    /// Exponential.
    Exp,
    /// Natural logarithm.
    Ln,
}

impl Func {
    /// The name used in model files and printed expressions.
    pub fn name(self) -> &'static str {
        match self {
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Exp => "exp",
            Func::Ln => "ln",
        }
    }

    /// Applies the function to an `f64`.
    pub fn apply(self, x: f64) -> f64 {
        match self {
            Func::Sin => x.sin(),
            Func::Cos => x.cos(),
            Func::Tan => x.tan(),
            Func::Exp => x.exp(),
            Func::Ln => x.ln(),
        }
    }
}

/// One node of the graph. Children are handles to earlier nodes, so the arena is a topologically
/// sorted DAG.
///
/// Invariants kept by the constructors in [`crate::ops`] (and relied on by every pass):
/// an `Add` has at least two terms, none of them an `Add`, at most one constant (first), and no two
/// terms that differ only by their numeric coefficient; a `Mul` has at least two factors, none of
/// them a `Mul`, at most one constant (first, never 0 or 1 unless overflow prevented folding), and no
/// two factors with the same base; operands are sorted by [`crate::order`]. A `Pow` whose base's
/// integer powers change the base (a number, a product, or a power such as `x^2` that does not
/// combine with a fractional exponent) carries a proper fractional exponent `0 < f < 1`, the integer
/// part having been split off and distributed; a positive numeric base under a root is an integer
/// that is no perfect power (`sqrt(8)` is `2 * sqrt(2)`, `sqrt(1/2)` is `sqrt(2) / 2`); and division
/// by zero is always `0^-1`.
#[derive(Clone, PartialEq, Eq, Hash, Debug)]
pub enum Node {
    /// An exact rational constant.
    Num(Rational),
    /// A symbol.
    Sym(Symbol),
    /// A sum.
    Add(Box<[Expr]>),
    /// A product.
    Mul(Box<[Expr]>),
    /// `base ^ exponent`.
    Pow(Expr, Expr),
    /// A function of one argument.
    Call(Func, Expr),
    /// `atan2(y, x)`.
    Atan2(Expr, Expr),
}

#[derive(Clone, Debug)]
struct SymbolData {
    name: String,
    kind: SymbolKind,
    /// The start of the symbol's place in the canonical order ([`crate::order::symbol_key`]).
    key: u64,
    /// The position of the symbol's node, interned with the symbol so that [`Symbol::expr`] needs
    /// no look-up.
    node: u32,
}

/// The integers at the first positions of every arena, in order: zero and one, where
/// [`Expr::ZERO`] and [`Expr::ONE`] point, then the other constants made most often.
const FIXED_INTEGERS: [i128; 5] = [0, 1, -1, 2, -2];

/// Nodes are reference-counted so that [`Expr::with_node`] can hand one out without holding the
/// arena's borrow: a caller's closure may then build expressions (which interns) without panicking.
struct Arena {
    nodes: Vec<Rc<Node>>,
    /// The start of each node's place in the canonical order ([`crate::order::node_key`]), by
    /// position: most comparisons of operands are then one comparison of integers.
    keys: Vec<u64>,
    /// The position of every node, found by the node's hash: a table of positions rather than a
    /// map from nodes, so that a node is hashed once whether it is found or inserted, and is not
    /// stored twice.
    index: HashTable<u32>,
    symbols: Vec<SymbolData>,
    /// The position of every symbol, found by the hash of its kind and name: as for nodes, a table
    /// of positions, so that a look-up by `&str` allocates nothing and the name is stored once.
    symbol_index: HashTable<u32>,
}

impl Arena {
    /// Room for the nodes and symbols of a model's whole derivation (about two thousand nodes and
    /// a hundred symbols for the pendulum), so that the indexes are not rehashed on the way there.
    fn with_capacity() -> Arena {
        const NODES: usize = 1 << 12;
        const SYMBOLS: usize = 1 << 8;
        let mut a = Arena {
            nodes: Vec::with_capacity(NODES),
            keys: Vec::with_capacity(NODES),
            index: HashTable::with_capacity(NODES),
            symbols: Vec::with_capacity(SYMBOLS),
            symbol_index: HashTable::with_capacity(SYMBOLS),
        };
        // The fixed integers first, where `Expr::ZERO`, `Expr::ONE` and `Expr::fixed_integer`
        // find them without a look-up: nearly every pass asks whether a node is zero or one, and
        // most constants made are -1 (every negation) or 2.
        for n in FIXED_INTEGERS {
            a.intern(Node::Num(Rational::int(n)));
        }
        a
    }

    fn intern(&mut self, node: Node) -> u32 {
        if let Node::Call(Func::Sin | Func::Cos, x) = node
            && matches!(*self.nodes[x.id as usize], Node::Add(_))
        {
            TRIG_OF_SUMS.set(true);
        }
        self.find_or_insert(node_hash(&node), node, |node, n| n == node, |node| node)
    }

    /// [`Arena::intern`] of a sum (`sum`) or a product of `operands`, which are copied into a
    /// list of the arena's only when the node is new.
    fn intern_list(&mut self, sum: bool, operands: &[Expr]) -> u32 {
        self.find_or_insert(
            list_hash(sum, operands),
            operands,
            |operands, n| match n {
                Node::Add(ts) => sum && **ts == **operands,
                Node::Mul(fs) => !sum && **fs == **operands,
                _ => false,
            },
            |operands| {
                let list = Box::from(operands);
                if sum {
                    Node::Add(list)
                } else {
                    Node::Mul(list)
                }
            },
        )
    }

    /// The position of the node that `hash` and `is` find for `probe`, or of the one `make`
    /// builds from it.
    fn find_or_insert<P>(
        &mut self,
        hash: u64,
        probe: P,
        is: impl Fn(&P, &Node) -> bool,
        make: impl FnOnce(P) -> Node,
    ) -> u32 {
        let nodes = &self.nodes;
        let found = self.index.entry(
            hash,
            |&id| is(&probe, &nodes[id as usize]),
            |&id| node_hash(&nodes[id as usize]),
        );
        match found {
            Entry::Occupied(entry) => *entry.get(),
            Entry::Vacant(entry) => {
                let id =
                    u32::try_from(self.nodes.len()).expect("expression arena exceeds 2^32 nodes");
                entry.insert(id);
                let node = make(probe);
                let key = crate::order::node_key(
                    &node,
                    |e| self.keys[e.id as usize],
                    |s| self.symbols[s.id as usize].key,
                );
                self.keys.push(key);
                self.nodes.push(Rc::new(node));
                id
            }
        }
    }

    fn symbol(&mut self, name: &str, kind: SymbolKind) -> u32 {
        let symbols = &self.symbols;
        let found = self.symbol_index.entry(
            symbol_hash(kind, name),
            |&id| symbols[id as usize].kind == kind && symbols[id as usize].name == name,
            |&id| symbol_hash(symbols[id as usize].kind, &symbols[id as usize].name),
        );
        let entry = match found {
            Entry::Occupied(entry) => return *entry.get(),
            Entry::Vacant(entry) => entry,
        };
        let id = u32::try_from(self.symbols.len()).expect("more than 2^32 symbols");
        entry.insert(id);
        self.symbols.push(SymbolData {
            name: name.to_string(),
            kind,
            key: crate::order::symbol_key(name, kind),
            node: 0,
        });
        // After the symbol's data, which the node's order key is made from.
        let node = self.intern(Node::Sym(Symbol {
            id,
            _not_send: PhantomData,
        }));
        self.symbols[id as usize].node = node;
        id
    }
}

/// The hash that finds `node` in the arena's index. A list is hashed as [`list_hash`] does, so that
/// [`Arena::intern_list`] finds a node from a borrowed list without building one.
fn node_hash(node: &Node) -> u64 {
    match node {
        Node::Add(ts) => list_hash(true, ts),
        Node::Mul(fs) => list_hash(false, fs),
        _ => FxBuildHasher.hash_one(node),
    }
}

fn list_hash(sum: bool, operands: &[Expr]) -> u64 {
    FxBuildHasher.hash_one((sum, operands))
}

fn symbol_hash(kind: SymbolKind, name: &str) -> u64 {
    FxBuildHasher.hash_one((kind, name))
}

/// Room for the entries of a thread-local memo over one model's derivation (at most one per node
/// of the arena, whose size [`Arena::with_capacity`] anticipates), so that it is not rehashed over
/// and over on the way there; a memo that grows past it rehashes as any map does.
pub(crate) fn memo_map<K, V>() -> FxHashMap<K, V> {
    FxHashMap::with_capacity_and_hasher(1 << 10, Default::default())
}

/// A value per node, in a vector indexed by arena position (`T::default()` for a node never set):
/// the nodes a pass meets sit close together in the arena, so the map is dense, and a look-up is
/// an index where a hash map would hash and probe. Positions only identify nodes here; nothing is
/// ordered by them.
///
/// Like [`Expr`], a map is not `Send`: its positions mean something only in its thread's arena.
#[derive(Clone, Debug, Default)]
pub struct NodeMap<T> {
    values: Vec<T>,
    thread: std::marker::PhantomData<*const ()>,
}

impl<T> NodeMap<T> {
    /// An empty map.
    pub fn new() -> NodeMap<T> {
        NodeMap {
            values: Vec::new(),
            thread: std::marker::PhantomData,
        }
    }

    /// How many positions the map holds without growing.
    #[inline]
    pub fn room(&self) -> usize {
        self.values.len()
    }

    /// The value set for `e`, `None` for a node past the map's room.
    #[inline]
    pub fn get_ref(&self, e: Expr) -> Option<&T> {
        self.values.get(e.id as usize)
    }
}

impl<T: Copy + Default> NodeMap<T> {
    /// The value set for `e`, `T::default()` for a node never set.
    #[inline]
    pub fn get(&self, e: Expr) -> T {
        self.get_ref(e).copied().unwrap_or_default()
    }
}

impl<T: Clone + Default> NodeMap<T> {
    /// A map with room for the nodes up to position `room`, so that setting them grows nothing
    /// (a map grown node by node is reallocated and copied several times over).
    pub fn with_room(room: usize) -> NodeMap<T> {
        NodeMap {
            values: vec![T::default(); room],
            thread: std::marker::PhantomData,
        }
    }

    /// A map with room for every node of `nodes`.
    pub fn for_nodes(nodes: &[Expr]) -> NodeMap<T> {
        NodeMap::with_room(nodes.iter().map(|e| e.index() + 1).max().unwrap_or(0))
    }

    /// The value for `e`, to set.
    pub fn get_mut(&mut self, e: Expr) -> &mut T {
        let i = e.id as usize;
        if i >= self.values.len() {
            self.values.resize(i + 1, T::default());
        }
        &mut self.values[i]
    }
}

/// A set of nodes.
pub type NodeSet = NodeMap<bool>;

impl NodeSet {
    /// Adds `e`; whether it was new.
    #[inline]
    pub fn insert(&mut self, e: Expr) -> bool {
        !std::mem::replace(self.get_mut(e), true)
    }
}

/// The results of a pure function of expressions, by node.
pub type ExprMemo = NodeMap<Option<Expr>>;

impl ExprMemo {
    /// Remembers `r` as the result for `e`.
    #[inline]
    pub fn insert(&mut self, e: Expr, r: Expr) {
        *self.get_mut(e) = Some(r);
    }
}

thread_local! {
    static ARENA: RefCell<Arena> = RefCell::new(Arena::with_capacity());
}

/// A read-only view of the current thread's arena, for passes that walk many nodes (the canonical
/// order) and would otherwise pay a thread-local lookup and a clone per node.
pub(crate) struct View<'a>(&'a Arena);

impl View<'_> {
    /// The node behind `e`.
    pub(crate) fn node(&self, e: Expr) -> &Node {
        &self.0.nodes[e.id as usize]
    }

    /// The order key of `e` ([`crate::order::node_key`]).
    pub(crate) fn key(&self, e: Expr) -> u64 {
        self.0.keys[e.id as usize]
    }

    /// How many nodes the arena holds: every handle's [`Expr::index`] is below it.
    pub(crate) fn len(&self) -> usize {
        self.0.nodes.len()
    }

    /// The name and kind of `s`.
    pub(crate) fn symbol(&self, s: Symbol) -> (&str, SymbolKind) {
        let d = &self.0.symbols[s.id as usize];
        (&d.name, d.kind)
    }

    /// The order key of `s` ([`crate::order::symbol_key`]).
    pub(crate) fn symbol_key(&self, s: Symbol) -> u64 {
        self.0.symbols[s.id as usize].key
    }
}

/// Runs `f` with a view of the arena. `f` must not build expressions or symbols: the arena is
/// borrowed for the duration, and interning would panic.
pub(crate) fn with_view<R>(f: impl FnOnce(&View<'_>) -> R) -> R {
    ARENA.with(|a| f(&View(&a.borrow())))
}

impl Expr {
    /// Interns a node that is already canonical. Only the constructors in [`crate::ops`] call this.
    pub(crate) fn intern(node: Node) -> Expr {
        Expr::from_id(ARENA.with(|a| a.borrow_mut().intern(node)))
    }

    /// The sum of `terms`, which must already be canonical (see [`Expr::intern`]).
    pub(crate) fn intern_sum(terms: &[Expr]) -> Expr {
        Expr::from_id(ARENA.with(|a| a.borrow_mut().intern_list(true, terms)))
    }

    /// The product of `factors`, which must already be canonical (see [`Expr::intern`]).
    pub(crate) fn intern_product(factors: &[Expr]) -> Expr {
        Expr::from_id(ARENA.with(|a| a.borrow_mut().intern_list(false, factors)))
    }

    /// The constant zero: the first node of every arena.
    pub(crate) const ZERO: Expr = Expr::from_id(0);

    /// The constant one: the second node of every arena.
    pub(crate) const ONE: Expr = Expr::from_id(1);

    /// The integer `n`, if it is one of those every arena holds at a fixed position.
    #[inline]
    pub(crate) fn fixed_integer(n: i128) -> Option<Expr> {
        let id = FIXED_INTEGERS.iter().position(|&m| m == n)?;
        Some(Expr::from_id(id as u32))
    }

    const fn from_id(id: u32) -> Expr {
        Expr {
            id,
            _not_send: PhantomData,
        }
    }

    /// The node behind this handle (a clone: nodes are small, children are handles).
    pub fn node(self) -> Node {
        self.peek(Node::clone)
    }

    /// Runs `f` on the node without cloning it. `f` may build other expressions.
    pub fn with_node<R>(self, f: impl FnOnce(&Node) -> R) -> R {
        f(&self.shared())
    }

    /// The node, shared: no deep clone, and no borrow of the arena held while the caller uses it.
    #[inline]
    pub(crate) fn shared(self) -> Rc<Node> {
        ARENA.with(|a| Rc::clone(&a.borrow().nodes[self.id as usize]))
    }

    /// Runs `f` on the node while the arena is borrowed: cheaper than [`Expr::with_node`], but `f`
    /// must not build expressions or symbols (interning would find the arena borrowed and panic).
    pub(crate) fn peek<R>(self, f: impl FnOnce(&Node) -> R) -> R {
        ARENA.with(|a| f(&a.borrow().nodes[self.id as usize]))
    }

    /// The position of the node in the arena: unique per expression in this thread, but dependent on
    /// construction history, so never used for ordering or output.
    pub fn index(self) -> usize {
        self.id as usize
    }

    // The accessors from here on are `#[inline]` so that codegen's passes, which ask them of
    // nearly every node they meet, do not pay a call into this crate each time.

    /// The constant value, if this is a number.
    #[inline]
    pub fn as_num(self) -> Option<Rational> {
        self.peek(|n| match n {
            Node::Num(r) => Some(*r),
            _ => None,
        })
    }

    /// The symbol, if this is one.
    #[inline]
    pub fn as_symbol(self) -> Option<Symbol> {
        self.peek(|n| match n {
            Node::Sym(s) => Some(*s),
            _ => None,
        })
    }

    /// The function and its argument, if this is a call.
    #[inline]
    pub fn as_call(self) -> Option<(Func, Expr)> {
        self.peek(|n| match n {
            Node::Call(f, x) => Some((*f, *x)),
            _ => None,
        })
    }

    /// Whether this is a sum.
    #[inline]
    pub fn is_sum(self) -> bool {
        self.peek(|n| matches!(n, Node::Add(_)))
    }

    /// Whether this is the constant zero.
    pub fn is_zero(self) -> bool {
        // Constants are normalized, so zero is one node.
        self == Expr::ZERO
    }

    /// Whether this is the constant one.
    pub fn is_one(self) -> bool {
        self == Expr::ONE
    }
}

/// Whether this thread's arena holds a sine or cosine of a sum (`sin(q1 + q2)`): the angle-sum
/// identities need one, and most models have none, so that their search can be skipped.
pub fn trig_of_sums() -> bool {
    TRIG_OF_SUMS.get()
}

thread_local! {
    /// [`trig_of_sums`], beside the arena rather than in it: asked at every sum Horner's rule
    /// takes apart, it then needs no borrow of the arena.
    static TRIG_OF_SUMS: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

impl std::fmt::Debug for Expr {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Expr({self})")
    }
}

impl Symbol {
    /// The symbol with this name and kind, created on first use.
    pub fn new(name: &str, kind: SymbolKind) -> Symbol {
        let id = ARENA.with(|a| a.borrow_mut().symbol(name, kind));
        Symbol {
            id,
            _not_send: PhantomData,
        }
    }

    /// A model parameter.
    pub fn parameter(name: &str) -> Symbol {
        Symbol::new(name, SymbolKind::Parameter)
    }

    /// A generalized coordinate (its velocity and acceleration follow from [`Symbol::derivative`]).
    pub fn coordinate(name: &str) -> Symbol {
        Symbol::new(name, SymbolKind::Coordinate { order: 0 })
    }

    /// Time.
    pub fn time() -> Symbol {
        Symbol::new("t", SymbolKind::Time)
    }

    /// A control input.
    pub fn input(name: &str) -> Symbol {
        Symbol::new(name, SymbolKind::Input)
    }

    /// A disturbance channel.
    pub fn disturbance(name: &str) -> Symbol {
        Symbol::new(name, SymbolKind::Disturbance)
    }

    /// A free variable, constant in time.
    pub fn free(name: &str) -> Symbol {
        Symbol::new(name, SymbolKind::Free)
    }

    /// The name as written in the model (for a velocity or acceleration: the coordinate's name).
    pub fn name(self) -> String {
        ARENA.with(|a| a.borrow().symbols[self.id as usize].name.clone())
    }

    /// What the symbol stands for.
    #[inline]
    pub fn kind(self) -> SymbolKind {
        ARENA.with(|a| a.borrow().symbols[self.id as usize].kind)
    }

    /// For a coordinate or one of its derivatives: the next time derivative (q -> q' -> q''),
    /// `None` past the acceleration or for any other kind.
    pub fn derivative(self) -> Option<Symbol> {
        self.with_order(|order| (order < 2).then_some(order + 1))
    }

    /// For a coordinate's velocity or acceleration: the coordinate itself.
    pub fn base_coordinate(self) -> Option<Symbol> {
        self.with_order(|_| Some(0))
    }

    /// For a coordinate or one of its derivatives: the same coordinate at the derivative order
    /// `f` picks, looked up in one borrow of the arena (no allocation once it exists).
    fn with_order(self, f: impl FnOnce(u8) -> Option<u8>) -> Option<Symbol> {
        ARENA.with(|a| {
            let mut a = a.borrow_mut();
            let data = &a.symbols[self.id as usize];
            let SymbolKind::Coordinate { order } = data.kind else {
                return None;
            };
            let target = f(order)?;
            if target == order {
                return Some(self);
            }
            let name = data.name.clone();
            let id = a.symbol(&name, SymbolKind::Coordinate { order: target });
            Some(Symbol {
                id,
                _not_send: PhantomData,
            })
        })
    }

    /// The symbol as an expression.
    pub fn expr(self) -> Expr {
        Expr::from_id(ARENA.with(|a| a.borrow().symbols[self.id as usize].node))
    }
}

impl From<Symbol> for Expr {
    fn from(s: Symbol) -> Expr {
        s.expr()
    }
}
